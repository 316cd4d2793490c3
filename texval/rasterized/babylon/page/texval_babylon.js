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
// The emissive surroundings of reflection scenes (texval's, as texval.rasterized.reflections and the three.js page):
// radiance on the front side of each face, black behind. Front is the side the face's winding normal points to,
// seen from the eye of the pass being drawn (the camera or a probe face, from Babylon's bound view matrix), so it
// does not depend on how a render target is oriented.
const ENV_VS = `precision highp float;
attribute vec3 position; attribute vec2 uv; attribute vec3 fnormal;
uniform mat4 worldViewProjection; uniform mat4 view;
varying vec3 vPos; varying vec2 vUv; varying vec3 vFn; varying vec3 vEye;
void main() {
  vPos = position; vUv = uv; vFn = fnormal;
  vEye = -(view[3].xyz * mat3(view));
  gl_Position = worldViewProjection * vec4(position, 1.0);
}`;
const ENV_FS = `precision highp float;
varying vec3 vPos; varying vec2 vUv; varying vec3 vFn; varying vec3 vEye;
uniform vec3 emission; uniform float useTex; uniform sampler2D emissionTex;
void main() {
  vec3 e = useTex > 0.5 ? texture2D(emissionTex, vUv).rgb : emission;
  gl_FragColor = vec4(dot(vFn, vEye - vPos) > 0.0 ? e : vec3(0.0), 1.0);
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
	B.Effect.ShadersStore.texvalEnvVertexShader = ENV_VS;
	B.Effect.ShadersStore.texvalEnvFragmentShader = ENV_FS;
	const textures = {};
	for ( const t of args.textures ) {

		// rows arrive flipped by Python (row 0 = v = 0): sampled at (u, v) unchanged, linear float, clamped
		const tex = new B.RawTexture( new Float32Array( await fetchBlob( `tex${t.id}` ) ), t.width, t.height, B.Constants.TEXTUREFORMAT_RGBA,
			scene, false, false, B.Constants.TEXTURE_BILINEAR_SAMPLINGMODE, B.Constants.TEXTURETYPE_FLOAT );
		tex.wrapU = tex.wrapV = B.Constants.TEXTURE_CLAMP_ADDRESSMODE;
		tex.gammaSpace = false;
		textures[ t.id ] = tex;

	}
	S.blank = new B.RawTexture( new Float32Array( 4 ), 1, 1, B.Constants.TEXTUREFORMAT_RGBA, scene, false, false,
		B.Constants.TEXTURE_NEAREST_SAMPLINGMODE, B.Constants.TEXTURETYPE_FLOAT );
	const verts = new Float32Array( await fetchBlob( 'vertices' ) );
	const CORNER = args.corner_floats;
	S.objects = [];
	for ( const o of args.objects ) {

		// non-indexed: 3 corners per face, CORNER floats per corner (position, normal, uv, triangle, face normal)
		const n = 3 * o.n_faces;
		const base = o.voff;
		const pos = new Float32Array( 3 * n ), nrm = new Float32Array( 3 * n ), uv = new Float32Array( 2 * n ), tri = new Float32Array( n );
		const fn = new Float32Array( 3 * n );
		for ( let k = 0; k < n; k ++ ) {

			const q = base + CORNER * k;
			pos.set( verts.subarray( q, q + 3 ), 3 * k );
			nrm.set( verts.subarray( q + 3, q + 6 ), 3 * k );
			uv.set( verts.subarray( q + 6, q + 8 ), 2 * k );
			tri[ k ] = verts[ q + 8 ];
			fn.set( verts.subarray( q + 9, q + 12 ), 3 * k );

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
		mesh.setVerticesData( 'fnormal', fn, false, 3 );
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
		const env = new B.ShaderMaterial( `env${o.index}`, scene, 'texvalEnv', {
			attributes: [ 'position', 'uv', 'fnormal' ], uniforms: [ 'worldViewProjection', 'view', 'emission', 'useTex' ],
			samplers: [ 'emissionTex' ],
		} );
		env.backFaceCulling = false;
		env.setVector3( 'emission', new B.Vector3( ...o.material.emission ) );
		env.setFloat( 'useTex', o.material.emission_tex !== null ? 1.0 : 0.0 );
		env.setTexture( 'emissionTex', o.material.emission_tex !== null ? textures[ o.material.emission_tex ] : S.blank );
		mesh.material = white;
		mesh.receiveShadows = true;
		S.objects.push( { index: o.index, mesh, white, shaded, gbuf, env, casts: o.casts_shadows } );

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
	none: ( g ) => { g.filter = B.ShadowGenerator.FILTER_NONE; },  // explicit: Babylon's CascadedShadowGenerator defaults to PCF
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

		if ( spec.type === 'directional' && settings.cascades > 1 ) {

			// Babylon's CascadedShadowGenerator (WebGL 2): its own splits over the camera's minZ..maxZ
			gen = new B.CascadedShadowGenerator( settings.resolution, light, true );
			gen.numCascades = settings.cascades;
			gen.lambda = settings.cascade_lambda;
			gen.stabilizeCascades = settings.stabilize === 'on';
			gen.cascadeBlendPercentage = settings.cascade_blend;
			gen.autoCalcDepthBounds = settings.depth_bounds === 'auto';

		} else {

			gen = new B.ShadowGenerator( settings.resolution, light, true );

		}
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
		if ( gen.getCascadeTransformMatrix ) {

			// read back for texval's per-pixel texel size and bias in metres: each cascade's light transform and the
			// camera-space depth where it ends (the viewFrustumZ uniforms Babylon's shader selects the cascade by)
			info.cascades = [];
			for ( let c = 0; c < gen.numCascades; c ++ ) {

				info.cascades.push( { transform: Array.from( gen.getCascadeTransformMatrix( c ).m ), view_z: gen._viewSpaceFrustumsZ[ c ] } );

			}

		}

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

// Babylon's cube reflection: a ReflectionProbe at the capture point (float, linear space, no mipmaps: Babylon's
// defaults are 8-bit gamma-space with mipmaps) renders the emissive surroundings, mirrors left out of its render
// list; the mirror is a StandardMaterial whose reflectionTexture is the probe's cube (lighting off, every other
// term black), so its colour is Babylon's own per-pixel cube lookup along reflect(view, normal). With args.box
// the cube texture's boundingBoxSize / boundingBoxPosition switch Babylon to its local (box-projected) lookup.
// The probe's depth range is the active camera's minZ / maxZ (Babylon's rule), set to args.near / args.far
// for the capture and restored after.
async function reflect( args ) {

	const scene = S.scene;
	const gl = S.engine._gl;
	const cam = S.camera;
	const [ minZ, maxZ ] = [ cam.minZ, cam.maxZ ];
	cam.minZ = args.near;
	cam.maxZ = args.far;
	// StandardMaterial shades in gamma space: it turns a linear reflection texture to gamma (toGammaSpace) and back
	// to linear only when image processing is enabled and applied by a post process; with both flags (and no post
	// process attached to any camera) its output is linear, as texval reads it.
	const ipc = scene.imageProcessingConfiguration;
	const [ byPost, ipOn ] = [ ipc.applyByPostProcess, ipc.isEnabled ];
	ipc.isEnabled = true;
	ipc.applyByPostProcess = true;
	const probe = new B.ReflectionProbe( 'texvalProbe', args.resolution, scene, false, true, true );
	probe.position = new B.Vector3( ...args.capture );
	probe.refreshRate = B.RenderTargetTexture.REFRESHRATE_RENDER_ONCE;
	const mirrors = new Set( args.mirrors );
	for ( const o of S.objects ) if ( ! mirrors.has( o.index ) ) probe.renderList.push( o.mesh );
	const cube = probe.cubeTexture;
	// Babylon's probe sets invertZ = useRightHandedSystem, and StandardMaterial then reads the cube without its z
	// flip (REFLECTIONMAP_OPPOSITEZ = rightHanded ? !invertZ : invertZ): in a right-handed scene the reflection comes
	// out mirrored in z (measured on reflect_room, see texval.rasterized.babylon.renderer). args.invert_z is the
	// value texval sets (false, so that Babylon flips z in its lookup); the tests pass Babylon's own to show it.
	cube.invertZ = args.invert_z;
	if ( args.box ) {

		cube.boundingBoxSize = new B.Vector3( ...args.box.size );
		cube.boundingBoxPosition = new B.Vector3( ...args.box.position );

	}
	const mirrorMat = new B.StandardMaterial( 'texvalMirror', scene );
	mirrorMat.disableLighting = true;
	for ( const c of [ 'diffuseColor', 'specularColor', 'emissiveColor', 'ambientColor' ] ) mirrorMat[ c ] = new B.Color3( 0, 0, 0 );
	mirrorMat.reflectionTexture = cube;
	// drawn double-sided: with back-face culling Babylon's right-handed scene culls the front of texval's
	// counter-clockwise faces (measured on reflect_room's sphere, whose far inside was drawn instead)
	mirrorMat.backFaceCulling = false;
	for ( const o of S.objects ) {

		o.mesh.receiveShadows = false;
		o.mesh.material = o.index === args.mirror ? mirrorMat : o.env;

	}
	const capture = () => {

		const t0 = performance.now();
		cube.render( false );
		gl.finish();
		return performance.now() - t0;

	};
	const main = () => {

		S.rt.resetRefreshCounter();
		S.rt.refreshRate = 1;
		const t0 = performance.now();
		scene.render();
		gl.finish();
		return performance.now() - t0;

	};
	// compilation (and the probe's one scheduled render), not timed: every material ready before the timed passes
	for ( const o of S.objects ) await o.mesh.material.forceCompilationAsync( o.mesh );
	await scene.whenReadyAsync();
	capture();
	main();
	await scene.whenReadyAsync();
	main();
	const tCapture = capture();
	const tMain = main();
	const info = { texture_type: cube.textureType, gamma_space: cube.gammaSpace, invert_z: cube.invertZ,
		size: cube.getSize(), local: !! cube.boundingBoxSize, opposite_z: mirrorMat.getEffect().defines.includes( 'REFLECTIONMAP_OPPOSITEZ' ) };
	const out = { image: new Float32Array( ( await S.rt.readPixels() ).buffer.slice( 0 ) ) };
	for ( const o of S.objects ) { o.mesh.material = o.white; o.mesh.receiveShadows = true; }
	mirrorMat.dispose();
	probe.dispose();
	cam.minZ = minZ;
	cam.maxZ = maxZ;
	ipc.applyByPostProcess = byPost;
	ipc.isEnabled = ipOn;
	return { manifest: await postResults( 'reflect', out ), timing: { capture_ms: tCapture, main_pass_ms: tMain }, info };

}

// Babylon's image-based lighting of one receiver: a ReflectionProbe at the capture point (float, linear space, no
// mipmaps, the receiver left out of its render list, near / far as reflect's) renders the emissive surroundings;
// HDRFiltering.prefilter turns its cube into Babylon's prefiltered mip chain (GGX importance sampling with n = v,
// args.samples per texel, filtered importance sampling; mip l holds alphaG = 2^(l / 0.8) / size, mip 0 the capture);
// the receiver is a PBRMaterial at metallic 1, white albedo and roughness args.roughness (Babylon's perceptual
// roughness: alphaG = roughness^2 + 0.0005), lit by that cube only (no light, environmentIntensity 1, radiance and
// horizon occlusion off, double-sided as reflect's mirror), drawn twice: with brdf.useEnergyConservation (Babylon's
// default, the multiple-scattering factor 1 + F0 (1 / DFG.y - 1)) and without. Image processing as in reflect: enabled,
// applyByPostProcess, no post process, so PBR writes linear radiance, and skipFinalColorClamp (no 0..30 clamp). With args.box the
// cube keeps boundingBoxSize / boundingBoxPosition through the prefilter: Babylon's local (box-projected) lookup.
async function ibl( args ) {

	const scene = S.scene;
	const gl = S.engine._gl;
	const cam = S.camera;
	const [ minZ, maxZ ] = [ cam.minZ, cam.maxZ ];
	cam.minZ = args.near;
	cam.maxZ = args.far;
	const ipc = scene.imageProcessingConfiguration;
	const [ byPost, ipOn, noClamp ] = [ ipc.applyByPostProcess, ipc.isEnabled, ipc.skipFinalColorClamp ];
	ipc.isEnabled = true;
	ipc.applyByPostProcess = true;
	ipc.skipFinalColorClamp = true;  // PBR clamps its output to 0..30 otherwise (SKIPFINALCOLORCLAMP)
	const mat = new B.PBRMaterial( 'texvalIbl', scene );
	mat.metallic = 1.0;
	mat.roughness = args.roughness;
	mat.albedoColor = new B.Color3( 1, 1, 1 );
	mat.reflectivityColor = new B.Color3( 1, 1, 1 );
	mat.environmentIntensity = 1.0;
	mat.useRadianceOcclusion = false;
	mat.useHorizonOcclusion = false;
	mat.backFaceCulling = false;
	mat.brdf.useEnergyConservation = true;
	let probe = null;
	const prepare = async () => {

		if ( probe !== null ) probe.dispose();
		probe = new B.ReflectionProbe( 'texvalIblProbe', args.resolution, scene, false, true, true );
		probe.position = new B.Vector3( ...args.capture );
		probe.refreshRate = B.RenderTargetTexture.REFRESHRATE_RENDER_ONCE;
		for ( const o of S.objects ) if ( o.index !== args.receiver ) probe.renderList.push( o.mesh );
		const cube = probe.cubeTexture;
		cube.invertZ = args.invert_z;  // as reflect's (see there)
		if ( args.box ) {

			cube.boundingBoxSize = new B.Vector3( ...args.box.size );
			cube.boundingBoxPosition = new B.Vector3( ...args.box.position );

		}
		// consume the probe's one scheduled render (RENDER_ONCE): texval renders it itself, once, before prefiltering, and
		// a scheduled render after it would overwrite the prefiltered cube's mip 0 with the raw capture
		cube._shouldRender();
		for ( const o of S.objects ) {

			o.mesh.receiveShadows = false;
			o.mesh.material = o.index === args.receiver ? mat : o.env;

		}
		const t0 = performance.now();
		cube.render( false );
		gl.finish();
		const t1 = performance.now();
		const filter = new B.HDRFiltering( S.engine, { quality: args.samples } );
		await filter.prefilter( cube );
		gl.finish();
		const t2 = performance.now();
		mat.reflectionTexture = cube;
		return [ t1 - t0, t2 - t1, cube ];

	};
	const main = async () => {

		await mat.forceCompilationAsync( S.objects.find( ( o ) => o.index === args.receiver ).mesh );
		await scene.whenReadyAsync();
		S.rt.resetRefreshCounter();
		S.rt.refreshRate = 1;
		scene.render();
		gl.finish();
		S.rt.resetRefreshCounter();
		const t0 = performance.now();
		scene.render();
		gl.finish();
		const t = performance.now() - t0;
		return [ new Float32Array( ( await S.rt.readPixels() ).buffer.slice( 0 ) ), t ];

	};
	await prepare();
	await main(); // compilation, not timed
	const [ tCapture, tPrefilter, cube ] = await prepare();
	const [ image, tMain ] = await main();
	const defines = mat.getEffect() ? mat.getEffect().defines : '';
	mat.brdf.useEnergyConservation = false;
	const [ imageNoMs ] = await main();
	const definesOff = mat.getEffect() ? mat.getEffect().defines : '';
	const info = { texture_type: cube.textureType, size: cube.getSize(), prefiltered: !! cube._prefiltered,
		lod_generation_scale: cube.lodGenerationScale, lod_generation_offset: cube.lodGenerationOffset,
		mips: cube.getInternalTexture() ? Math.log2( cube.getSize().width ) + 1 : null,
		realtime_filtering: defines.includes( '#define REALTIME_FILTERING' ),
		lod_based: defines.includes( '#define LODBASEDMICROSFURACE' ), brdf_rgbd: defines.includes( '#define ENVIRONMENTBRDF_RGBD' ),
		height_correlated: defines.includes( '#define BRDF_V_HEIGHT_CORRELATED' ), opposite_z: defines.includes( '#define REFLECTIONMAP_OPPOSITEZ' ),
		energy_conservation: defines.includes( '#define MS_BRDF_ENERGY_CONSERVATION' ),
		final_clamp: ! defines.includes( '#define SKIPFINALCOLORCLAMP' ),
		energy_conservation_when_off: definesOff.includes( '#define MS_BRDF_ENERGY_CONSERVATION' ) };
	for ( const o of S.objects ) { o.mesh.material = o.white; o.mesh.receiveShadows = true; }
	mat.dispose();
	probe.dispose();
	cam.minZ = minZ;
	cam.maxZ = maxZ;
	ipc.applyByPostProcess = byPost;
	ipc.isEnabled = ipOn;
	ipc.skipFinalColorClamp = noClamp;
	return { manifest: await postResults( 'ibl', { image, image_no_ms: imageNoMs } ),
		timing: { capture_ms: tCapture, prefilter_ms: tPrefilter, main_pass_ms: tMain }, info };

}

// Babylon's default environment-BRDF LUT (BRDFTextureTools.GetEnvironmentBRDFTexture: a 256 x 256 RGBD PNG inside
// the package, expanded on the GPU), read back as PBRMaterial samples it: u = N.V, v = perceptual roughness. Returns
// its first two channels at every args.step-th texel (the read-back must fit the loaded view's cap) as float32 (half
// floats converted here), and its size and texture type.
async function brdfLut( args ) {

	const tex = B.BRDFTextureTools.GetEnvironmentBRDFTexture( S.scene );
	await new Promise( ( resolve ) => {

		const poll = () => ( tex.isReady() && ! tex.isRGBD ? resolve() : setTimeout( poll, 10 ) );
		poll();

	} );
	const size = tex.getSize();
	const raw = await tex.readPixels( 0, 0 );
	const value = raw instanceof Float32Array ? ( i ) => raw[ i ] : raw instanceof Uint16Array ? ( i ) => halfToFloat( raw[ i ] )
		: ( i ) => raw[ i ] / 255;
	const step = args.step;
	const rows = [], out = [];
	for ( let j = step >> 1; j < size.height; j += step ) {

		rows.push( j );
		for ( let i = step >> 1; i < size.width; i += step ) {

			const q = 4 * ( j * size.width + i );
			out.push( value( q ), value( q + 1 ) );

		}

	}
	return { manifest: await postResults( 'brdfLut', { lut: new Float32Array( out ) } ), info: { width: size.width,
		height: size.height, step, rows: rows.length, texture_type: tex.getInternalTexture().type, array: raw.constructor.name } };

}

function halfToFloat( h ) {

	const s = ( h & 0x8000 ) ? - 1 : 1;
	const e = ( h >> 10 ) & 0x1f;
	const f = h & 0x3ff;
	if ( e === 0 ) return s * Math.pow( 2, - 14 ) * ( f / 1024 );
	if ( e === 31 ) return f ? NaN : s * Infinity;
	return s * Math.pow( 2, e - 15 ) * ( 1 + f / 1024 );

}

window.texval = { ready: true, setup, loadScene, gbuffer, visibility, shaded, reflect, ibl, brdfLut };

} )();
