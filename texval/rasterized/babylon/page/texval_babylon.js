// texval's Babylon.js page: the browser side of texval.rasterized.babylon.
//
// Python (Playwright) calls window.texval's functions through page.evaluate;
// geometry comes from texval's loopback server as raw float32 bytes
// (/blob/<token>/<name>), read-backs go back as raw float32
// (/result/<token>/<name>). Every number comes from Python. Babylon's own
// ShadowGenerator, lights and StandardMaterial are used unmodified; only the
// G-buffer passes are small ShaderMaterials of texval's.
'use strict';
( function () {

const B = BABYLON;
const S = { token: null, engine: null, scene: null, camera: null, width: 0, height: 0, objects: [], rt: null };

async function fetchBlob( name ) {

	const r = await fetch( `/blob/${S.token}/${name}` );
	if ( ! r.ok ) throw new Error( `texval page: blob ${name}: HTTP ${r.status}` );
	return await r.arrayBuffer();

}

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

function setup( args ) {

	S.token = args.token;
	const canvas = document.createElement( 'canvas' );
	canvas.width = 4;
	canvas.height = 4;
	document.body.appendChild( canvas );
	S.engine = new B.Engine( canvas, false, { preserveDrawingBuffer: true, stencil: false, antialias: false, disableWebGL2Support: false }, false );
	const caps = S.engine.getCaps();
	const gl = S.engine._gl;
	const dbg = gl.getExtension( 'WEBGL_debug_renderer_info' );
	return {
		version: B.Engine.Version,
		webgl2: S.engine.webGLVersion >= 2,
		float_targets: !! caps.textureFloatRender,
		max_texture_size: caps.maxTextureSize,
		gl_renderer: dbg ? gl.getParameter( dbg.UNMASKED_RENDERER_WEBGL ) : gl.getParameter( gl.RENDERER ),
		gl_version: gl.getParameter( gl.VERSION ),
	};

}

// Babylon matrices are row-vector (M_babylon = M_gl^T): the GL matrix's column-major array is Babylon's m.
function babylonMatrix( rowMajorGL ) {

	const a = new Array( 16 );
	for ( let r = 0; r < 4; r ++ ) for ( let c = 0; c < 4; c ++ ) a[ c * 4 + r ] = rowMajorGL[ r * 4 + c ];
	return B.Matrix.FromArray( a );

}

const GBUF_VS = `precision highp float;
attribute vec3 position; attribute vec3 normal; attribute float tri;
uniform mat4 worldViewProjection;
varying vec3 vPos; varying vec3 vNrm; varying float vTri;
void main() { vPos = position; vNrm = normal; vTri = tri; gl_Position = worldViewProjection * vec4(position, 1.0); }`;
const GBUF_FS = `precision highp float;
varying vec3 vPos; varying vec3 vNrm; varying float vTri;
uniform float objectId; uniform int mode;
void main() {
  if (mode == 0) gl_FragColor = vec4(vPos, objectId + 1.0);
  else if (mode == 1) gl_FragColor = vec4(normalize(vNrm), 1.0);
  else gl_FragColor = vec4(floor(vTri + 0.5), objectId + 1.0, 0.0, 1.0);
}`;

async function loadScene( args ) {

	if ( S.scene ) S.scene.dispose();
	S.width = args.width;
	S.height = args.height;
	S.engine.setSize( args.width, args.height );
	const scene = new B.Scene( S.engine );
	S.scene = scene;
	// One place where handedness is reconciled: the scene is right-handed like texval, the camera's view and
	// projection are texval's own matrices (see texval.rasterized.babylon.renderer).
	scene.useRightHandedSystem = true;
	scene.clearColor = new B.Color4( 0, 0, 0, 0 );
	scene.ambientColor = new B.Color3( 0, 0, 0 );
	scene.imageProcessingConfiguration.isEnabled = false;
	scene.skipFrustumClipping = true;
	scene.autoClear = true;
	const cam = new B.TargetCamera( 'cam', new B.Vector3( 0, 0, 0 ), scene );
	cam.minZ = args.camera.near;
	cam.maxZ = args.camera.far;
	cam.upVector = new B.Vector3( ...args.camera.up );
	cam.setTarget( new B.Vector3( ...args.camera.target ) );
	cam.freezeProjectionMatrix( babylonMatrix( args.camera.proj ) );
	scene.activeCamera = cam;
	S.camera = cam;
	B.Effect.ShadersStore.texvalGbufVertexShader = GBUF_VS;
	B.Effect.ShadersStore.texvalGbufFragmentShader = GBUF_FS;
	const verts = new Float32Array( await fetchBlob( 'vertices' ) );
	S.objects = [];
	for ( const o of args.objects ) {

		// non-indexed: 3 corners per face, 9 floats per corner (position, normal, uv, triangle)
		const n = 3 * o.n_faces;
		const base = o.voff;
		const pos = new Float32Array( 3 * n ), nrm = new Float32Array( 3 * n ), uv = new Float32Array( 2 * n ), tri = new Float32Array( n );
		for ( let k = 0; k < n; k ++ ) {

			const q = base + 9 * k;
			pos.set( verts.subarray( q, q + 3 ), 3 * k );
			nrm.set( verts.subarray( q + 3, q + 6 ), 3 * k );
			uv.set( verts.subarray( q + 6, q + 8 ), 2 * k );
			tri[ k ] = verts[ q + 8 ];

		}
		const mesh = new B.Mesh( `obj${o.index}`, scene );
		const vd = new B.VertexData();
		vd.positions = pos;
		vd.normals = nrm;
		vd.uvs = uv;
		const idx = new Uint32Array( n );
		for ( let k = 0; k < n; k ++ ) idx[ k ] = k;
		vd.indices = idx;
		vd.applyToMesh( mesh, false );
		mesh.setVerticesData( 'tri', tri, false, 1 );
		mesh.alwaysSelectAsActiveMesh = true;
		const white = new B.StandardMaterial( `white${o.index}`, scene );
		white.diffuseColor = new B.Color3( 1, 1, 1 );
		white.specularColor = new B.Color3( 0, 0, 0 );
		white.emissiveColor = new B.Color3( 0, 0, 0 );
		white.ambientColor = new B.Color3( 0, 0, 0 );
		white.backFaceCulling = false;
		const shaded = white.clone( `shaded${o.index}` );
		shaded.diffuseColor = new B.Color3( ...o.material.albedo );
		shaded.emissiveColor = new B.Color3( ...o.material.emission );
		const gbuf = new B.ShaderMaterial( `gbuf${o.index}`, scene, 'texvalGbuf', {
			attributes: [ 'position', 'normal', 'tri' ], uniforms: [ 'worldViewProjection', 'objectId', 'mode' ],
		} );
		gbuf.backFaceCulling = false;
		gbuf.setFloat( 'objectId', o.index );
		mesh.material = white;
		mesh.receiveShadows = true;
		S.objects.push( { index: o.index, mesh, white, shaded, gbuf, casts: o.casts_shadows } );

	}
	S.rt = new B.RenderTargetTexture( 'out', { width: S.width, height: S.height }, scene, false, true, B.Constants.TEXTURETYPE_FLOAT,
		false, B.Constants.TEXTURE_NEAREST_SAMPLINGMODE, true, false );
	S.rt.activeCamera = cam;
	S.rt.renderList = S.objects.map( ( o ) => o.mesh );
	S.rt.clearColor = new B.Color4( 0, 0, 0, 0 );
	scene.customRenderTargets.push( S.rt );
	return { ok: true };

}

async function renderRT() {

	S.rt.resetRefreshCounter();
	S.rt.refreshRate = 1;
	S.scene.render();
	return new Float32Array( ( await S.rt.readPixels() ).buffer.slice( 0 ) );

}

async function gbuffer( args ) {

	const t0 = performance.now();
	for ( const o of S.objects ) o.mesh.material = o.gbuf;
	const out = {};
	for ( const [ mode, name ] of [ [ 0, 'position' ], [ 1, 'normal' ], [ 2, 'triangle' ] ] ) {

		for ( const o of S.objects ) o.gbuf.setInt( 'mode', mode );
		out[ name ] = await renderRT();

	}
	for ( const o of S.objects ) o.mesh.material = o.white;
	return { manifest: await postResults( 'gbuffer', out ), ms: performance.now() - t0 };

}

const FILTERS = {
	none: ( g ) => {},
	pcf: ( g ) => { g.usePercentageCloserFiltering = true; },
	pcss: ( g ) => { g.useContactHardeningShadow = true; },
	esm: ( g ) => { g.useExponentialShadowMap = true; },
	'blur-esm': ( g ) => { g.useBlurExponentialShadowMap = true; },
	'close-esm': ( g ) => { g.useCloseExponentialShadowMap = true; },
};
const QUALITY = { low: B.ShadowGenerator.QUALITY_LOW, medium: B.ShadowGenerator.QUALITY_MEDIUM, high: B.ShadowGenerator.QUALITY_HIGH };

function makeLight( spec, settings ) {

	const s = S.scene;
	let light;
	const V = ( a ) => new B.Vector3( ...a );
	if ( spec.type === 'spot' ) {

		light = new B.SpotLight( 'l', V( spec.position ), V( spec.direction ), spec.angle, 0, s );

	} else if ( spec.type === 'point' ) {

		light = new B.PointLight( 'l', V( spec.position ), s );

	} else {

		light = new B.DirectionalLight( 'l', V( spec.direction ), s );
		light.position = V( spec.position );
		if ( spec.ortho ) {

			light.autoUpdateExtends = false;
			light.shadowOrthoScale = 0;
			light.orthoLeft = spec.ortho.left;
			light.orthoRight = spec.ortho.right;
			light.orthoBottom = spec.ortho.bottom;
			light.orthoTop = spec.ortho.top;

		}

	}
	if ( spec.near !== null ) light.shadowMinZ = spec.near;
	if ( spec.far !== null ) light.shadowMaxZ = spec.far;
	light.diffuse = new B.Color3( ...spec.color );
	light.specular = new B.Color3( 0, 0, 0 );
	light.intensity = spec.intensity;
	let gen = null;
	if ( spec.cast_shadow ) {

		gen = new B.ShadowGenerator( settings.resolution, light, true );
		FILTERS[ settings.filter ]( gen );
		gen.filteringQuality = QUALITY[ settings.quality ];
		gen.bias = settings.bias;
		gen.normalBias = settings.normal_bias;
		gen.depthScale = settings.depth_scale;
		gen.contactHardeningLightSizeUVRatio = settings.light_size_uv;
		gen.getShadowMap().refreshRate = B.RenderTargetTexture.REFRESHRATE_RENDER_ONEVERYFRAME;
		for ( const o of S.objects ) if ( o.casts ) gen.addShadowCaster( o.mesh, false );

	}
	return { light, gen };

}

function median( a ) {

	const b = [ ...a ].sort( ( x, y ) => x - y );
	return b[ Math.floor( b.length / 2 ) ];

}

async function visibility( args ) {

	const { light, gen } = makeLight( args.light, args.settings );
	for ( const o of S.objects ) { o.mesh.material = o.white; o.mesh.receiveShadows = true; }
	let t0 = performance.now();
	const first0 = await renderRT();
	const first = performance.now() - t0;
	const times = [];
	let shadowed = first0;
	for ( let r = 0; r < Math.max( 1, args.repeat ); r ++ ) {

		t0 = performance.now();
		shadowed = await renderRT();
		times.push( performance.now() - t0 );

	}
	const info = { shadow_map: gen ? gen.getShadowMap().getSize() : null };
	if ( gen ) {

		const m = gen.getTransformMatrix();
		info.transform = Array.from( m.m );
		info.depth_values = [ light.getDepthMinZ( S.camera ), light.getDepthMaxZ( S.camera ) ];
		if ( args.light.type === 'directional' ) info.ortho = [ light.orthoLeft, light.orthoRight, light.orthoBottom, light.orthoTop ];

	}
	for ( const o of S.objects ) o.mesh.receiveShadows = false;
	await renderRT();  // recompile without SHADOW defines before the timed lit pass
	const lit = [];
	let unshadowed = null;
	for ( let r = 0; r < Math.max( 1, args.repeat ); r ++ ) {

		t0 = performance.now();
		unshadowed = await renderRT();
		lit.push( performance.now() - t0 );

	}
	for ( const o of S.objects ) o.mesh.receiveShadows = true;
	if ( gen ) gen.dispose();
	light.dispose();
	return {
		manifest: await postResults( 'visibility', { shadowed, unshadowed } ),
		timing: { first_ms: first, full_ms: median( times ), lit_ms: median( lit ) }, info,
	};

}

async function shaded( args ) {

	const made = args.lights.map( ( l ) => makeLight( l, args.settings ) );
	for ( const o of S.objects ) { o.mesh.material = o.shaded; o.mesh.receiveShadows = true; }
	let t0 = performance.now();
	let img = await renderRT();
	const first = performance.now() - t0;
	const times = [];
	for ( let r = 0; r < Math.max( 1, args.repeat ); r ++ ) {

		t0 = performance.now();
		img = await renderRT();
		times.push( performance.now() - t0 );

	}
	for ( const o of S.objects ) o.mesh.material = o.white;
	for ( const { light, gen } of made ) { if ( gen ) gen.dispose(); light.dispose(); }
	return { manifest: await postResults( 'shaded', { shaded: img } ), timing: { first_ms: first, technique_ms: median( times ) } };

}

window.texval = { ready: true, setup, loadScene, gbuffer, visibility, shaded };

} )();
