// Build a small scene with three.js and write it as .glb with three's own GLTFExporter.
//
//   node tests/scenes/threejs_export_glb.mjs SPEC.json OUT.glb [THREE_DIR]
//
// THREE_DIR: the three package folder (node_modules/three, the one
// texval.rasterized.threejs.session.find_three checks); default: the
// repository's node_modules/three.
//
// SPEC.json gives the numbers (tests/scenes/test_real_exporters.py writes it
// and writes the same scene as a format-1 TOML file): a floor, a group holding
// a box and a sphere, a hard-edged SpotLight (penumbra 0) and a named
// PerspectiveCamera. Lengths in metres, angles in degrees, the light's
// intensity in candela (three's physically based units).
//
// node has no FileReader, which GLTFExporter's binary path uses to read its
// Blobs back as an ArrayBuffer: the stand-in below does that with
// Blob.arrayBuffer() (node 18+ has Blob).
import { readFileSync, writeFileSync } from 'node:fs';
import { resolve } from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';

const [ specPath, outPath, threeArg ] = process.argv.slice( 2 );
const threeDir = resolve( threeArg || fileURLToPath( new URL( '../../node_modules/three', import.meta.url ) ) );
// the exporter imports 'three' itself, which resolves to the same build/three.module.js
const THREE = await import( pathToFileURL( resolve( threeDir, 'build/three.module.js' ) ).href );
const { GLTFExporter } = await import( pathToFileURL( resolve( threeDir, 'examples/jsm/exporters/GLTFExporter.js' ) ).href );

class FileReaderStandIn {
	readAsArrayBuffer( blob ) {
		blob.arrayBuffer().then( ( buf ) => {
			this.result = buf;
			if ( this.onload ) this.onload( { target: this } );
			if ( this.onloadend ) this.onloadend( { target: this } );
		} );
	}
}
globalThis.FileReader = globalThis.FileReader || FileReaderStandIn;

const spec = JSON.parse( readFileSync( specPath, 'utf8' ) );
const deg = THREE.MathUtils.degToRad;

function material( name, rgb ) {
	// linear RGB, as scene format 1 gives albedo; metalness 0 and roughness 1 is texval's diffuse
	const m = new THREE.MeshStandardMaterial( { metalness: 0.0, roughness: 1.0 } );
	m.color.setRGB( rgb[ 0 ], rgb[ 1 ], rgb[ 2 ], THREE.LinearSRGBColorSpace );
	m.name = name;
	return m;
}

const scene = new THREE.Scene();
scene.name = spec.name;

const floorMat = material( 'floor', spec.floor.albedo );
const grey = material( 'grey', spec.albedo );

const floor = new THREE.Mesh( new THREE.PlaneGeometry( spec.floor.size, spec.floor.size ), floorMat );
floor.name = 'floor';
floor.rotation.x = - Math.PI / 2; // PlaneGeometry lies in xy facing +z: turn it to face +y
scene.add( floor );

const group = new THREE.Group();
group.name = 'group';
group.position.fromArray( spec.group.position );
group.rotation.y = deg( spec.group.rotate_y );
scene.add( group );

const box = new THREE.Mesh( new THREE.BoxGeometry( spec.box.size, spec.box.size, spec.box.size ), grey );
box.name = 'box';
box.position.fromArray( spec.box.position );
box.rotation.y = deg( spec.box.rotate_y );
group.add( box );

const s = spec.sphere;
const sphere = new THREE.Mesh( new THREE.SphereGeometry( s.radius, s.width_segments, s.height_segments ), grey );
sphere.name = 'sphere';
sphere.position.fromArray( s.position );
group.add( sphere );

const L = spec.spot;
const spot = new THREE.SpotLight( 0xffffff, L.intensity_cd, 0, deg( L.angle ), 0, 2 );
spot.name = 'key';
spot.position.fromArray( L.position );
spot.lookAt( new THREE.Vector3().fromArray( L.target ) ); // a light looks down its -z, as glTF's do
// three aims a SpotLight at its target; GLTFExporter writes the node's -z. The
// target as a child at (0, 0, -1) makes both the same (and the exporter quiet).
spot.add( spot.target );
spot.target.position.set( 0, 0, - 1 );
scene.add( spot );

const C = spec.camera;
const camera = new THREE.PerspectiveCamera( C.fov_y, C.resolution[ 0 ] / C.resolution[ 1 ], C.near, C.far );
camera.name = C.name;
camera.position.fromArray( C.position );
camera.lookAt( new THREE.Vector3().fromArray( C.look_at ) );
scene.add( camera );

scene.updateMatrixWorld( true );
const glb = await new GLTFExporter().parseAsync( scene, { binary: true } );
writeFileSync( outPath, Buffer.from( glb ) );
console.log( `wrote ${outPath} (${glb.byteLength} bytes, three r${THREE.REVISION})` );
