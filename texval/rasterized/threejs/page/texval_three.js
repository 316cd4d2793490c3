// texval's three.js page: the browser side of texval.rasterized.threejs.
//
// Python (Playwright) calls the functions on window.texval through
// page.evaluate; big inputs (geometry, textures) are fetched as binary from
// texval's loopback server (/blob/<token>/<name>), and every read-back is
// POSTed back to it as raw float32 bytes (/result/<token>/<name>). Every
// number comes from Python: nothing here chooses a setting. three.js's own
// shadow, lighting and environment-map code is used unmodified; only the
// G-buffer passes (camera-relative position, interpolated normal, object id)
// and the emissive environment of the reflection scenes are small
// ShaderMaterials of texval's.
import * as THREE from 'three';

const S = {
	token: null,
	renderer: null,
	camera: null,
	scene: null,
	width: 0,
	height: 0,
	target: null,
	objects: [], // { index, mesh, pos, nrm, white, shaded, env, mirror, opacity }
	textures: {},
	lights: [],
	console: [],
};

const SHADOW_TYPES = { basic: THREE.BasicShadowMap, pcf: THREE.PCFShadowMap, vsm: THREE.VSMShadowMap };
const SIDES = { front: THREE.FrontSide, back: THREE.BackSide, double: THREE.DoubleSide };

// ---------------------------------------------------------------- transfer
async function fetchBlob( name ) {

	const r = await fetch( `/blob/${S.token}/${name}` );
	if ( ! r.ok ) throw new Error( `texval page: blob ${name}: HTTP ${r.status}` );
	return await r.arrayBuffer();

}

// POST the named Float32Arrays as one body; returns the manifest Python splits it with.
async function postResults( name, arrays ) {

	let total = 0;
	const manifest = [];
	for ( const [ key, arr ] of Object.entries( arrays ) ) {

		manifest.push( { name: key, offset: total, length: arr.length } );
		total += arr.length;

	}
	const body = new Float32Array( total );
	for ( const m of manifest ) body.set( arrays[ m.name ], m.offset );
	const r = await fetch( `/result/${S.token}/${name}`, { method: 'POST', body: new Blob( [ body ] ) } );
	if ( ! r.ok ) throw new Error( `texval page: result ${name}: HTTP ${r.status}` );
	return manifest;

}

function readTarget( rt ) {

	const buf = new Float32Array( rt.width * rt.height * 4 );
	S.renderer.readRenderTargetPixels( rt, 0, 0, rt.width, rt.height, buf );
	return buf;

}

function setMatrix( m, rowMajor ) {

	m.set( ...rowMajor );
	return m;

}

// ---------------------------------------------------------------- set-up
function setup( args ) {

	S.token = args.token;
	const canvas = document.createElement( 'canvas' );
	canvas.width = 1;
	canvas.height = 1;
	const renderer = new THREE.WebGLRenderer( { canvas, antialias: false, alpha: true, preserveDrawingBuffer: false } );
	renderer.setPixelRatio( 1 );
	renderer.toneMapping = THREE.NoToneMapping;
	renderer.outputColorSpace = THREE.LinearSRGBColorSpace;
	renderer.shadowMap.enabled = true;
	renderer.shadowMap.autoUpdate = true;
	renderer.setClearColor( 0x000000, 0.0 );
	S.renderer = renderer;
	const gl = renderer.getContext();
	const dbg = gl.getExtension( 'WEBGL_debug_renderer_info' );
	return {
		revision: THREE.REVISION,
		webgl2: renderer.capabilities.isWebGL2 !== false && gl instanceof WebGL2RenderingContext,
		gl_version: gl.getParameter( gl.VERSION ),
		gl_renderer: dbg ? gl.getParameter( dbg.UNMASKED_RENDERER_WEBGL ) : gl.getParameter( gl.RENDERER ),
		max_texture_size: renderer.capabilities.maxTextureSize,
		float_targets: !! gl.getExtension( 'EXT_color_buffer_float' ),
		user_agent: navigator.userAgent,
	};

}

const GBUF_VERT = /* glsl */`
	#ifdef TRI_ID
	attribute float triId;
	flat varying float vTri;
	#endif
	varying vec3 vPos;
	varying vec3 vNrm;
	varying vec2 vUv;
	void main() {
		vec4 wp = modelMatrix * vec4( position, 1.0 );
		vPos = wp.xyz;
		vNrm = normal;
		vUv = uv;
		#ifdef TRI_ID
		vTri = triId;
		#endif
		gl_Position = projectionMatrix * viewMatrix * wp;
	}`;

// mode 0: camera-relative position and object id + 1; mode 1: interpolated normal;
// mode 2 (TRI_ID, on the unindexed copy of the same triangles): the triangle's index.
// Alpha test as three's (opacity map's first channel below the threshold: discard).
const GBUF_FRAG = /* glsl */`
	uniform float objectId;
	uniform int mode;
	uniform bool useOpacity;
	uniform sampler2D opacityTex;
	uniform float alphaThreshold;
	#ifdef TRI_ID
	flat varying float vTri;
	#endif
	varying vec3 vPos;
	varying vec3 vNrm;
	varying vec2 vUv;
	void main() {
		if ( useOpacity && texture2D( opacityTex, vUv ).g < alphaThreshold ) discard;
		#ifdef TRI_ID
		gl_FragColor = vec4( vTri, objectId + 1.0, 0.0, 1.0 );
		#else
		if ( mode == 0 ) gl_FragColor = vec4( vPos, objectId + 1.0 );
		else gl_FragColor = vec4( normalize( vNrm ), 1.0 );
		#endif
	}`;

// The emissive environment of reflection scenes: radiance on the front side, black behind
// and on every non-emissive surface (as texval.rasterized.reflections).
const ENV_FRAG = /* glsl */`
	uniform vec3 emission;
	uniform bool useEmissionTex;
	uniform sampler2D emissionTex;
	varying vec3 vPos;
	varying vec3 vNrm;
	varying vec2 vUv;
	void main() {
		vec3 e = useEmissionTex ? texture2D( emissionTex, vUv ).rgb : emission;
		gl_FragColor = vec4( gl_FrontFacing ? e : vec3( 0.0 ), 1.0 );
	}`;

function makeTexture( t, buf ) {

	// rows arrive flipped by Python (row 0 = v = 0), so three samples (u, v) unchanged
	const tex = new THREE.DataTexture( new Float32Array( buf ), t.width, t.height, THREE.RGBAFormat, THREE.FloatType );
	tex.colorSpace = THREE.NoColorSpace;
	tex.wrapS = tex.wrapT = THREE.ClampToEdgeWrapping;
	tex.magFilter = THREE.LinearFilter;
	tex.minFilter = THREE.LinearFilter;
	tex.generateMipmaps = false;
	tex.flipY = false;
	tex.needsUpdate = true;
	return tex;

}

async function loadScene( meta ) {

	disposeScene();
	S.width = meta.width;
	S.height = meta.height;
	const scene = new THREE.Scene();
	scene.background = null;
	S.scene = scene;

	const camera = new THREE.PerspectiveCamera();
	camera.matrixAutoUpdate = false;
	camera.matrixWorldAutoUpdate = false;
	setMatrix( camera.matrixWorldInverse, meta.camera.view );
	camera.matrix.copy( camera.matrixWorldInverse ).invert();
	camera.matrixWorld.copy( camera.matrix );
	setMatrix( camera.projectionMatrix, meta.camera.proj );
	camera.projectionMatrixInverse.copy( camera.projectionMatrix ).invert();
	S.camera = camera;

	S.target = new THREE.WebGLRenderTarget( meta.width, meta.height, {
		type: THREE.FloatType, format: THREE.RGBAFormat, minFilter: THREE.NearestFilter, magFilter: THREE.NearestFilter,
		depthBuffer: true, generateMipmaps: false, samples: 0,
	} );

	for ( const t of meta.textures ) S.textures[ t.id ] = makeTexture( t, await fetchBlob( `tex${t.id}` ) );
	const fl = new Float32Array( await fetchBlob( 'vertices' ) );
	const ix = new Uint32Array( await fetchBlob( 'indices' ) );

	for ( const o of meta.objects ) {

		const g = new THREE.BufferGeometry();
		const nv = o.n_vertices;
		g.setAttribute( 'position', new THREE.BufferAttribute( fl.subarray( o.voff, o.voff + 3 * nv ), 3 ) );
		g.setAttribute( 'normal', new THREE.BufferAttribute( fl.subarray( o.voff + 3 * nv, o.voff + 6 * nv ), 3 ) );
		g.setAttribute( 'uv', new THREE.BufferAttribute( fl.subarray( o.voff + 6 * nv, o.voff + 8 * nv ), 2 ) );
		g.setIndex( new THREE.BufferAttribute( ix.subarray( o.foff, o.foff + 3 * o.n_faces ), 1 ) );
		g.computeBoundingSphere();
		g.computeBoundingBox();

		const m = o.material;
		const opacity = m.opacity !== null ? S.textures[ m.opacity ] : null;
		const gbufUniforms = () => ( {
			objectId: { value: o.index }, mode: { value: 0 }, useOpacity: { value: opacity !== null },
			opacityTex: { value: opacity }, alphaThreshold: { value: 0.5 },
		} );
		const pos = new THREE.ShaderMaterial( { vertexShader: GBUF_VERT, fragmentShader: GBUF_FRAG, uniforms: gbufUniforms(), side: THREE.DoubleSide } );
		const nrm = new THREE.ShaderMaterial( { vertexShader: GBUF_VERT, fragmentShader: GBUF_FRAG, uniforms: gbufUniforms(), side: THREE.DoubleSide } );
		nrm.uniforms.mode.value = 1;
		const tri = new THREE.ShaderMaterial( { vertexShader: GBUF_VERT, fragmentShader: GBUF_FRAG, uniforms: gbufUniforms(), side: THREE.DoubleSide, defines: { TRI_ID: 1 } } );
		// the same triangles unindexed, each carrying its index (a flat varying needs one vertex per corner)
		const gTri = g.toNonIndexed();
		const ids = new Float32Array( 3 * o.n_faces );
		for ( let k = 0; k < ids.length; k ++ ) ids[ k ] = Math.floor( k / 3 );
		gTri.setAttribute( 'triId', new THREE.BufferAttribute( ids, 1 ) );
		gTri.computeBoundingSphere();

		// visibility: white Lambert, three's own shading and shadows
		const white = new THREE.MeshLambertMaterial( { color: new THREE.Color( 1, 1, 1 ), side: THREE.DoubleSide } );
		if ( opacity !== null ) white.alphaMap = opacity;

		// the ordinary frame: the object's albedo (or map), emission, on three's Lambert
		const shaded = new THREE.MeshLambertMaterial( { side: THREE.DoubleSide } );
		shaded.color.setRGB( m.albedo[ 0 ], m.albedo[ 1 ], m.albedo[ 2 ], THREE.LinearSRGBColorSpace );
		if ( m.albedo_tex !== null ) shaded.map = S.textures[ m.albedo_tex ];
		shaded.emissive.setRGB( m.emission[ 0 ], m.emission[ 1 ], m.emission[ 2 ], THREE.LinearSRGBColorSpace );
		if ( m.emission_tex !== null ) shaded.emissiveMap = S.textures[ m.emission_tex ];
		if ( opacity !== null ) shaded.alphaMap = opacity;

		// reflections: emissive environment, and the mirror material (built per capture)
		const env = new THREE.ShaderMaterial( {
			vertexShader: GBUF_VERT, fragmentShader: ENV_FRAG, side: THREE.DoubleSide,
			uniforms: {
				emission: { value: new THREE.Vector3( ...m.emission ) }, useEmissionTex: { value: m.emission_tex !== null },
				emissionTex: { value: m.emission_tex !== null ? S.textures[ m.emission_tex ] : null },
			},
		} );

		const mesh = new THREE.Mesh( g, pos );
		mesh.matrixAutoUpdate = false;
		mesh.castShadow = o.casts_shadows;
		mesh.receiveShadow = true;
		scene.add( mesh );
		S.objects.push( { index: o.index, type: m.type, castsShadows: o.casts_shadows, mesh, geometry: g, gTri, pos, nrm, tri, white, shaded, env, opacity } );

	}
	scene.updateMatrixWorld( true );
	return { objects: S.objects.length };

}

function disposeScene() {

	removeLights();
	for ( const o of S.objects ) {

		o.geometry.dispose();
		o.gTri.dispose();
		for ( const k of [ 'pos', 'nrm', 'tri', 'white', 'shaded', 'env' ] ) o[ k ].dispose();

	}
	S.objects = [];
	for ( const t of Object.values( S.textures ) ) t.dispose();
	S.textures = {};
	if ( S.target ) S.target.dispose();
	S.target = null;
	S.scene = null;

}

// ---------------------------------------------------------------- lights
function removeLights() {

	for ( const l of S.lights ) {

		S.scene.remove( l );
		if ( l.target ) S.scene.remove( l.target );
		l.dispose();

	}
	S.lights = [];

}

// One three.js light from Python's spec (texval.conventions.threejs_light + the fitted shadow camera).
function makeLight( spec, settings ) {

	const c = new THREE.Color();
	c.setRGB( spec.color[ 0 ], spec.color[ 1 ], spec.color[ 2 ], THREE.LinearSRGBColorSpace );
	let light;
	if ( spec.type === 'spot' ) light = new THREE.SpotLight( c, spec.intensity, spec.distance, spec.angle, spec.penumbra, spec.decay );
	else if ( spec.type === 'point' ) light = new THREE.PointLight( c, spec.intensity, spec.distance, spec.decay );
	else light = new THREE.DirectionalLight( c, spec.intensity );
	light.position.set( ...spec.position );
	if ( light.target ) {

		light.target.position.set( ...spec.target );
		S.scene.add( light.target );

	}
	light.castShadow = spec.cast_shadow;
	const sh = light.shadow;
	sh.mapSize.set( settings.resolution, settings.resolution );
	sh.bias = settings.bias;
	sh.normalBias = settings.normal_bias;
	sh.radius = settings.radius;
	sh.blurSamples = settings.blur_samples;
	const cam = spec.shadow_camera;
	sh.camera.up.set( ...cam.up );
	sh.camera.near = cam.near;
	sh.camera.far = cam.far;
	if ( spec.type === 'directional' ) {

		sh.camera.left = cam.left;
		sh.camera.right = cam.right;
		sh.camera.top = cam.top;
		sh.camera.bottom = cam.bottom;

	}
	sh.camera.updateProjectionMatrix();
	S.scene.add( light );
	light.updateMatrixWorld( true );
	if ( light.target ) light.target.updateMatrixWorld( true );
	S.lights.push( light );
	return light;

}

function applySettings( settings, which ) {

	const type = SHADOW_TYPES[ settings.shadow_type ];
	S.renderer.shadowMap.type = type;
	const side = SIDES[ settings.shadow_side_resolved ];
	for ( const o of S.objects ) {

		for ( const mat of [ o.white, o.shaded ] ) {

			mat.shadowSide = side;
			const at = o.opacity !== null ? settings.alpha_threshold : 0.0;
			if ( mat.alphaTest !== at ) {

				mat.alphaTest = at;
				mat.needsUpdate = true;

			}

		}
		o.pos.uniforms.alphaThreshold.value = settings.alpha_threshold;
		o.nrm.uniforms.alphaThreshold.value = settings.alpha_threshold;
		o.mesh.material = o[ which ];
		o.mesh.visible = true;

	}

}

function renderTimed( readBack = true ) {

	const t0 = performance.now();
	S.renderer.setRenderTarget( S.target );
	S.renderer.render( S.scene, S.camera );
	const buf = readBack ? readTarget( S.target ) : null;
	S.renderer.setRenderTarget( null );
	return [ buf, performance.now() - t0 ];

}

function median( xs ) {

	const s = [ ...xs ].sort( ( a, b ) => a - b );
	const n = s.length;
	return n % 2 ? s[ ( n - 1 ) / 2 ] : 0.5 * ( s[ n / 2 - 1 ] + s[ n / 2 ] );

}

// ---------------------------------------------------------------- passes
async function gbuffer( args ) {

	removeLights();
	const out = {};
	const t0 = performance.now();
	for ( const [ which, name ] of [ [ 'pos', 'position' ], [ 'nrm', 'normal' ], [ 'tri', 'triangle' ] ] ) {

		for ( const o of S.objects ) {

			o.mesh.geometry = which === 'tri' ? o.gTri : o.geometry;
			o.mesh.material = o[ which ];
			o[ which ].uniforms.alphaThreshold.value = args.alpha_threshold;
			o.mesh.visible = true;

		}
		out[ name ] = renderTimed()[ 0 ];

	}
	for ( const o of S.objects ) o.mesh.geometry = o.geometry;
	const ms = performance.now() - t0;
	return { manifest: await postResults( 'gbuffer', out ), ms };

}

// One light alone on white Lambert materials, no ambient: shadowed and unshadowed renders.
async function visibility( args ) {

	removeLights();
	applySettings( args.settings, 'white' );
	makeLight( args.light, args.settings );
	const setReceive = ( on ) => { for ( const o of S.objects ) o.mesh.receiveShadow = on; };
	setReceive( true );
	const tc = performance.now();
	renderTimed( true ); // compiles the programs and allocates the shadow map (not timed)
	const first = performance.now() - tc;
	// warm: the shadowed render (shadow pass + lit pass + read-back), and the lit pass alone
	// with the map already rendered; the shadow pass is the difference (medians of args.repeat)
	let shadowed = null;
	const fulls = [], lits = [];
	for ( let k = 0; k < args.repeat; k ++ ) {

		const [ buf, ms ] = renderTimed( true );
		shadowed = buf;
		fulls.push( ms );
		S.renderer.shadowMap.autoUpdate = false;
		S.renderer.shadowMap.needsUpdate = false;
		lits.push( renderTimed( true )[ 1 ] );
		S.renderer.shadowMap.autoUpdate = true;

	}
	const full = median( fulls ), lit = median( lits );
	setReceive( false ); // receiveShadow is a uniform in r187: the same program, shadow factor 1
	const [ unshadowed ] = renderTimed( true );
	setReceive( true );
	const l = S.lights[ 0 ];
	const info = {
		shadow_map: l.shadow.map ? { width: l.shadow.map.width, height: l.shadow.map.height, cube: !! l.shadow.map.isWebGLCubeRenderTarget } : null,
		camera: { near: l.shadow.camera.near, far: l.shadow.camera.far, fov: l.shadow.camera.fov ?? null,
			left: l.shadow.camera.left ?? null, right: l.shadow.camera.right ?? null, top: l.shadow.camera.top ?? null, bottom: l.shadow.camera.bottom ?? null },
		shadow_matrix: l.shadow.matrix.elements.slice(),
		camera_view: l.shadow.camera.matrixWorldInverse.elements.slice(),
		camera_proj: l.shadow.camera.projectionMatrix.elements.slice(),
	};
	removeLights();
	return {
		manifest: await postResults( 'visibility', { shadowed, unshadowed } ),
		timing: { first_ms: first, full_ms: full, lit_ms: lit }, info,
	};

}

// The ordinary frame: every requested light at its intensity, the objects' albedos, three's shadows.
async function shaded( args ) {

	removeLights();
	applySettings( args.settings, 'shaded' );
	for ( const spec of args.lights ) makeLight( spec, args.settings );
	for ( const o of S.objects ) o.mesh.receiveShadow = true;
	const tc = performance.now();
	renderTimed( true ); // compilation, not timed
	const first = performance.now() - tc;
	const times = [];
	let img = null;
	for ( let k = 0; k < args.repeat; k ++ ) {

		const [ buf, ms ] = renderTimed( true );
		times.push( ms );
		img = buf;

	}
	removeLights();
	return { manifest: await postResults( 'shaded', { shaded: img } ), timing: { first_ms: first, technique_ms: median( times ), runs_ms: times } };

}

// three's cube-map reflection: a CubeCamera at the capture point renders the emissive
// environment (mirrors hidden) into a float cube target; the mirror is a MeshLambertMaterial
// with that envMap, combine MixOperation and reflectivity 1, so its colour is exactly the
// envMap lookup along three's per-pixel reflect( cameraToFrag, worldNormal ).
async function reflect( args ) {

	removeLights();
	const R = args.resolution;
	const rt = new THREE.WebGLCubeRenderTarget( R, {
		type: THREE.FloatType, format: THREE.RGBAFormat, minFilter: THREE.LinearFilter, magFilter: THREE.LinearFilter, generateMipmaps: false,
	} );
	const cubeCam = new THREE.CubeCamera( args.near, args.far, rt );
	cubeCam.position.set( ...args.capture );
	cubeCam.updateMatrixWorld( true );
	const mirrorMat = new THREE.MeshLambertMaterial( { color: new THREE.Color( 0, 0, 0 ), envMap: rt.texture, combine: THREE.MixOperation, reflectivity: 1.0, side: THREE.FrontSide } );
	const mirrors = new Set( args.mirrors );
	const setCapture = () => {

		for ( const o of S.objects ) {

			o.mesh.material = o.env;
			o.mesh.visible = ! mirrors.has( o.index );

		}

	};
	const setMain = () => {

		for ( const o of S.objects ) {

			o.mesh.visible = true;
			o.mesh.material = mirrors.has( o.index ) ? ( o.index === args.mirror ? mirrorMat : o.env ) : o.env;

		}

	};
	const capture = () => {

		setCapture();
		const gl = S.renderer.getContext();
		const t0 = performance.now();
		cubeCam.update( S.renderer, S.scene );
		gl.finish();
		return performance.now() - t0;

	};
	const main = () => {

		setMain();
		return renderTimed( true );

	};
	capture();
	main(); // compilation, not timed
	const tCapture = capture();
	const [ img, tMain ] = main();
	for ( const o of S.objects ) o.mesh.material = o.pos;
	mirrorMat.dispose();
	rt.dispose();
	return { manifest: await postResults( 'reflect', { image: img } ), timing: { capture_ms: tCapture, main_pass_ms: tMain } };

}

// three's image-based lighting: a CubeCamera at the capture point renders the emissive
// environment (the receiver hidden) into a float cube target, PMREMGenerator.fromCubemap
// prefilters it, and the receiver is a MeshStandardMaterial with that envMap, white
// (linear), metalness 1 (F0 = F90 = 1, so Schlick's Fresnel is 1) and roughness
// args.roughness (three's perceptual roughness, sqrt of format 1's GGX alpha). No light,
// no tone mapping: the receiver's colour is three's split sum plus its multiple-scattering term.
async function ibl( args ) {

	removeLights();
	const R = args.resolution;
	const rt = new THREE.WebGLCubeRenderTarget( R, {
		type: THREE.FloatType, format: THREE.RGBAFormat, minFilter: THREE.LinearFilter, magFilter: THREE.LinearFilter, generateMipmaps: false,
	} );
	const cubeCam = new THREE.CubeCamera( args.near, args.far, rt );
	cubeCam.position.set( ...args.capture );
	cubeCam.updateMatrixWorld( true );
	const pmrem = new THREE.PMREMGenerator( S.renderer );
	const mat = new THREE.MeshStandardMaterial( { metalness: 1.0, roughness: args.roughness, side: THREE.FrontSide } );
	mat.color.setRGB( 1, 1, 1, THREE.LinearSRGBColorSpace );
	const gl = S.renderer.getContext();
	let envRT = null;
	const prepare = () => {

		for ( const o of S.objects ) {

			o.mesh.material = o.env;
			o.mesh.visible = o.index !== args.receiver;

		}
		const t0 = performance.now();
		cubeCam.update( S.renderer, S.scene );
		gl.finish();
		const t1 = performance.now();
		if ( envRT !== null ) envRT.dispose();
		envRT = pmrem.fromCubemap( rt.texture );
		gl.finish();
		const t2 = performance.now();
		if ( mat.envMap === null ) mat.needsUpdate = true; // the program changes once: envMap or not
		mat.envMap = envRT.texture;
		for ( const o of S.objects ) {

			o.mesh.visible = true;
			o.mesh.material = o.index === args.receiver ? mat : o.env;

		}
		return [ t1 - t0, t2 - t1 ];

	};
	prepare();
	renderTimed( true ); // compilation, not timed
	const [ tCapture, tPrefilter ] = prepare();
	const [ img, tMain ] = renderTimed( true );
	for ( const o of S.objects ) o.mesh.material = o.pos;
	mat.dispose();
	envRT.dispose();
	pmrem.dispose();
	rt.dispose();
	return { manifest: await postResults( 'ibl', { image: img } ),
		timing: { capture_ms: tCapture, prefilter_ms: tPrefilter, main_pass_ms: tMain } };

}

window.addEventListener( 'error', ( e ) => S.console.push( String( e.message ) ) );

window.texval = { setup, loadScene, gbuffer, visibility, shaded, reflect, ibl, ready: true, revision: THREE.REVISION };
