"""Every tolerance the renderer-vs-reference tests use, with its justification.

Kept in one module so that a change of tolerance is one visible diff.
"""

#: Camera agreement: both renderers put the surface at a pixel centre on the
#: same ray; GL interpolates camera-relative float32 positions, Mitsuba
#: intersects float32 triangles. Measured 6e-6 m on spot_cube; the required
#: bound is 1e-4 m.
POSITION_TOL_M = 1e-4

#: Shadow quality at 2048 texels with a working bias.
ACNE_MAX = 0.001
LEAK_MAX = 0.01
BOUNDARY_MAX_PX = 0.5
#: At bias 0 a nearest-compare shadow map self-shadows about half its lit
#: receivers (the stored depth is above or below the receiver at random).
ACNE_AT_ZERO_BIAS_MIN = 0.1

#: The constant bias at which texval's library scenes are acne-free at 2048
#: texels (one texel is 3-7 mm there): 0.02 m. Shared with DEFAULT_BIAS.
WORKING_BIAS = 0.02

#: Far from the origin (50 km): acne and leak rates within this of the
#: untranslated scene. Camera-relative rebasing in float64 gives identical
#: rates (measured difference 0 on spot_cube, directional_cube and
#: point_ring at 2048 texels, bias 0.02); rebasing in float32 snaps the
#: vertices to the 3.9 mm float32 grid at 50 km and changes acne by
#: 3.3e-5..7.5e-5 and leaks by 2.2e-4..5.4e-4 (4 to 16 pixels). 1e-5 is below
#: one pixel of the smaller set (about 30,000 shadowed receivers, 3e-5 each).
FAR_RATE_TOL = 1e-5
#: Negative control: rebased on the world origin at 50 km, the reference's
#: visibility differs on at least this share of the receivers (measured
#: 0.17 on spot_cube: Mitsuba's ray offsets grow with the coordinates).
FAR_NO_REBASE_MIN_DIFF = 0.02

#: Cube-map seams: the error rate within SEAM_BAND_TEXELS of a face edge may
#: exceed the rate elsewhere by at most this factor (plus SEAM_ABS_SLACK, so
#: that a handful of pixels in a small band cannot fail the test). The same
#: bound holds for three.js's cube shadow maps (the test's claim does not
#: depend on the renderer; point_ring at 512 texels, 256 x 256 view, both
#: faces in the map: band / elsewhere measured 0.0034 / 0.0034 at
#: shadow.bias -0.002, 0 / 0.0022 at -0.01; three's defaults 0 / 0.0018).
SEAM_BAND_TEXELS = 4
SEAM_MAX_RATIO = 2.0
SEAM_ABS_SLACK = 0.002

#: Grazing light: acne must be gone at GRAZING_HIGH times texel_world *
#: tan(theta), and still present at GRAZING_LOW times it. With nearest
#: sampling the stored depth is off by at most half a texel's slope, so the
#: measured threshold is near 0.5 (measured: 6e-5 acne at 0.5, 0.25 at 0.25).
GRAZING_HIGH = 1.0
GRAZING_LOW = 0.25
GRAZING_ACNE_PRESENT = 0.01

#: scalar_rgb and llvm_ad_rgb visibility: differ only where a shadow ray
#: grazes an edge (float rounding of different code paths).
VARIANT_MAX_DIFF_SHARE = 0.001

#: Specular maps: share of the specular plane's pixels whose
#: difference from the noisy reference is significant (z-test, Sidak level
#: 0.01). The BRDFs agree to 1e-6, so only what the reference integrates and
#: the rasterizer does not (the texture and the lobe varying across a pixel)
#: can remain; the required bound is 1 %.
SPECULAR_SIGNIFICANT_MAX = 0.01

#: Opacity maps, receivers behind the fence with shadow_alpha on: within the
#: usual shadow-map error. Acne excludes the 2 px band around the slat
#: edges, so the ACNE_MAX of an opaque caster applies; leaks count every
#: shadowed receiver, edge pixels included, and the slats' edges are dense
#: there (boundary pixels are about 10 % of the region), so the leak bound
#: is that of a 0.5 px edge displacement over that edge density.
CUTOUT_ACNE_MAX = ACNE_MAX
CUTOUT_LEAK_MAX = 0.05
#: With shadow_alpha off the gaps (about 30 % of the fence) are shadowed:
#: the error must be at least this, and this many times that of on.
CUTOUT_OFF_MIN = 0.2
CUTOUT_OFF_RATIO = 10.0
#: Coverage error at alpha threshold 0.5 against the reference's first hit
#: with opacity >= 0.5: both test the same bilinear opacity at the same
#: point; only pixels whose opacity is within float rounding of 0.5 differ.
COVERAGE_MAX = 0.002

# -- the reference's shaded image and receivers ------------------------------

#: Reference against moderngl shaded images of the 3-light scene, away from
#: shadow edges: the required bound on the median per-channel ratio. Both
#: sides evaluate the same closed forms in float32 (diffuse and the glossy
#: blend of brdf.glsl, intensity / d^2 or irradiance, times V); measured
#: |median - 1| below 1e-7 per channel.
SHADED_MEDIAN_RATIO_TOL = 0.01
#: ... and per pixel: at least SHADED_RATIO_SHARE of those pixels have a
#: ratio within SHADED_RATIO_BAND of 1 (measured: the 1st to 99th
#: percentiles lie within 1.1e-6; what remains are shadow-map errors away
#: from edges, acne and leaks, below 0.1 % at the working bias).
SHADED_RATIO_BAND = 1e-3
SHADED_RATIO_SHARE = 0.99
#: Pixels within this distance of any light's reference shadow edge, and the
#: 1-px silhouettes, are left out of that comparison: there the shadow map's
#: edge displacement (about 0.1 px at 2048 texels) decides V, not the shading.
SHADED_EDGE_BAND_PX = 3
#: Reordering the lights: each light's term is computed exactly as before,
#: only the float64 sum's order changes before the cast to float32, so at
#: most one float32 rounding step (relative to the image's maximum; measured
#: 0.0).
SHADED_REORDER_REL_TOL = 1e-6
#: The shaded image against the sum of Mitsuba `direct` renders with one
#: light each (exact: one emitter, no selection): the same BSDF and emitter
#: code evaluated by Mitsuba's C++ integrator, so only shadow rays that graze
#: an edge may differ (float rounding of the two ray set-ups). Share of
#: pixels differing by more than SHADED_SUM_ABS_TOL (relative to the image's
#: maximum); measured 0 pixels above 1e-7.
SHADED_SUM_ABS_TOL = 1e-4
SHADED_SUM_MAX_SHARE = 1e-3
#: Shaded image against the analytic albedo / pi * sum_k E_k cos_k V_k of a
#: diffuse scene: float32 shading against float64 (about 1e-7 relative) and
#: Mitsuba's spot falloff, which is smooth in the last 1e-4 of the cone's
#: angle (SPOT_BEAM_FRACTION): share of pixels off by more than
#: SHADED_ANALYTIC_REL_TOL.
SHADED_ANALYTIC_REL_TOL = 1e-4
SHADED_ANALYTIC_MAX_SHARE = 1e-3

#: glTF round trip: positions are float32 in glTF (POSITION), and
#: the writer stores them in object space, where the library's coordinates
#: are at most a few metres: one float32 step is 4.8e-7 m at 4-8 m, so a
#: rounding is under 1e-6 m (the required bound). Measured: 3.0e-8 m at most.
GLTF_POSITION_TOL_M = 1e-6
#: Unit normals and texture coordinates also pass through float32
#: (2^-24 relative rounding, well under this).
GLTF_FLOAT32_TOL = 1e-6
#: What glTF keeps as JSON numbers (float64: node matrices, camera, light
#: intensities and angles) changes only by double rounding in the unit
#: conversions (radians, 683 lm/W, a square root of the GGX alpha).
GLTF_FLOAT64_TOL = 1e-12
#: Face normals recomputed from float32-rounded vertices: the error is about
#: the position rounding over the edge length, 3e-8 m / 0.03 m (the edges of
#: a 0.7 m icosphere at 4 subdivisions) = 1e-6; measured 1.1e-6.
GLTF_FACE_NORMAL_TOL = 1e-5

#: three.js. V = shadowed / unshadowed of the same three.js
#: program with the shadow factor 1 or not: on fully lit pixels the two
#: renders are bit-identical but for that factor, so V is 1 to float32
#: rounding.
THREE_V_LIT_EXACT = 1e-6
#: A PCF (or bilinear) shadow edge is fractional only within this many
#: shadow-map texels of the true edge: three's PCF spreads 5 taps over
#: shadow.radius (1) texels, each a 2 x 2 bilinear compare (1 texel more).
THREE_PCF_EDGE_TEXELS = 2.5
#: three's unshadowed Lambert against I cos(theta) / (pi d^2): float32
#: arithmetic in the shader (1e-4 relative), on top of the change over the
#: sample's offset from the pixel centre (THREE_INTERPOLATION_PX).
THREE_LAMBERT_REL = 1e-4
#: Library scenes at a 128 x 128 view with three's default 512 maps (PCF,
#: back faces in the map, bias 0): acne + leak, measured 0.003-0.012 (the
#: leaks are the back-face maps' contact peter-panning); 0.03 is 2.5x that.
THREE_SMALL_ERROR_MAX = 0.03
#: The same with front and back faces in the map and bias 0 (shadow_side
#: double): about half the lit receivers self-shadow (measured 0.49-0.54).
THREE_DOUBLE_SIDED_ACNE_MIN = 0.2
#: Bias sign and size through three itself: the flip of a receiver 0.5 m
#: behind its caster is predicted by threejs_bias_metres; at 0.8x and 1.25x
#: of the predicted bias the receiver must be fully shadowed / fully lit on
#: this share of its pixels (all but the caster's edge band).
THREE_BIAS_FLIP_SHARE = 0.99
#: three's cube-map reflection against moderngl's (the same lookup of the
#: same capture at the same resolution): both sample float cube maps
#: bilinearly along r; the mean absolute difference over the mirror's
#: pixels is bounded by the texel-level filtering differences at face
#: seams and texel centres (measured below 0.01), far below the parallax
#: error both share (MAE about 0.1 on reflect_room).
THREE_MIRROR_VS_MODERNGL_MAE = 0.01
#: three.js on SwiftShader interpolates attributes from vertices snapped to
#: its sub-pixel grid (4 sub-pixel bits: 1/16 px), so each vertex moves up
#: to sqrt(2)/32 px, and a pixel's interpolated position (a convex
#: combination of its triangle's vertices) at most that much: the screen
#: distance of three's interpolated position from its pixel centre
#: (measured 0.011 median, 0.037 max over spot_cube's pixels at 256 x 256).
THREE_INTERPOLATION_PX = 2.0**0.5 / 32

# -- reflections of lit surroundings ------------------------------------------

#: The mirror reference against Mitsuba's own ``path`` integrator (one
#: pixel-centre sample, no Russian roulette) where that is exact: emissive
#: rooms with mirrors only, every bounce of the bowl included. The two follow
#: the same rays; the reflected direction is formed in world space here and in
#: the shading frame by Mitsuba's conductor, and that float32 rounding moves a
#: bilinear texture lookup by a hair: measured largest difference 9.1e-5
#: (reflect_concave), 3.1e-5 (reflect_room), on radiance up to 1.
MIRROR_PATH_MAX_DIFF = 2e-4
#: The reference on single-bounce mirror pixels of the lit room against
#: Mitsuba's ``path`` (max_depth 3, no Russian roulette, each light alone with
#: the emissive wall blackened, so that next-event estimation at the hit is
#: deterministic) plus ``path`` (max_depth 2) of the emission alone. Same
#: rounding as above; measured with a point and a spot light: mean 7e-8,
#: largest 3.3e-4 (one pixel, on a glossy lobe). A pixel whose shadow
#: ray grazes an edge could flip between the two codes: the outlier share
#: (difference above LIT_PATH_OUTLIER_DIFF) is bounded rather than required 0.
LIT_PATH_MAE_MAX = 1e-5
LIT_PATH_OUTLIER_DIFF = 1e-3
LIT_PATH_OUTLIER_SHARE = 1e-3
#: Reordering the lights changes only the order of a float32 sum.
LIGHT_ORDER_ATOL = 1e-6
#: The raster cube-map capture against the exact environment map at its texel
#: centres (what a perfect capture from the same point holds): both shade the
#: same surface point with the same BRDFs, so only shadow-map edges (2048
#: texels, bias 0.02) differ. Measured MAE 2.0e-5 and 0.04 % of texels off by
#: more than 0.01 with a point, a spot and a directional light.
CAPTURE_MAE_MAX = 2e-4
CAPTURE_OUTLIER_DIFF = 0.01
CAPTURE_OUTLIER_SHARE = 0.002
#: Lit room: box projection must score at most 1/5 of the plain cube map's
#: MAE (measured 0.0023 against 0.066, 29x).
LIT_BOX_GAIN_MIN = 5.0
#: The view's own lit surfaces (not the mirror) against the reference: the
#: shadow module's lighting shader, shadow-map edges aside (measured 9e-6).
LIT_REST_MAE_MAX = 1e-3
#: A 64-texel shadow map instead of 2048 must visibly worsen what the mirror
#: shows under box projection (measured 0.018 against 0.0023): the capture
#: uses the shadow settings it is given.
COARSE_SHADOW_GAIN_MIN = 3.0

#: HDR-FLIP of a pair and of the same pair scaled by 10: FLIP takes its
#: exposure range from the reference, so the scores agree up to float32
#: rounding inside FLIP (measured relative difference 4e-7).
FLIP_HDR_SCALE_REL = 1e-4

#: depth-bilinear on a plane (tests/test_analytic_planes.py): bilinear
#: interpolation of the plane's affine window depth reproduces it, so
#: w - w' is only rounding: float32 w and d24 depth (about 2e-7 m at 4 m) and
#: the sampler's sub-texel weight precision (8 bits on many GPUs: at most
#: A / 256, 4e-5 m for the 512-texel map's slope A = 0.01 m per texel).
#: Measured on llvmpipe: 3e-6 m. Nearest sampling is off by up to A / 2 =
#: 5e-3 m on the same pixels.
BILINEAR_PLANE_DEPTH_TOL_M = 1e-4
#: The nearest-sampled differences must exceed the bilinear tolerance by this
#: factor on the same pixels (the test tells the two filters apart).
BILINEAR_NEAREST_SEPARATION = 10.0
#: depth-bilinear on spot_cube against numpy's bilinear interpolation of the
#: read-back map, 99th percentile over receivers: the lookup point comes from
#: the reference's surface points (within 1e-4 m of the rasterizer's), which
#: moves it by under 1 % of a texel; where the map holds a depth edge
#: (silhouettes) that moves w' by more, hence a percentile.
BILINEAR_MAP_TOL_M = 1e-4

#: Planar receiver, nearest sampling: the largest |w - w'| equals the
#: prediction's worst case (A + C) / 2 up to this relative amount (float32
#: depths, and for the spot map the texel size changing across one texel).
#: Measured: 1.0001 (directional), 1.002 (spot).
PLANAR_BOUND_EXCESS = 0.01
#: ... and the 99th percentile of |w - w'| / bound is that of offsets
#: uniform over the texel (0.99 for a slope along a grid axis), up to this:
#: the pixel centres sample the offsets quasi-randomly, about 27,000 of them.
PLANAR_BOUND_P99_TOL = 0.02
#: Predicted critical bias A (1/2 - 0.001) of the aligned planar receiver:
#: A is computed per pixel from the float32 texel width, then bisected to
#: 1e-9 and rounded to 9 digits.
PLANAR_PREDICTED_CRITICAL_RTOL = 1e-4
#: Measured critical bias on the same plane: 0.001 of about 27,000 pixels is
#: 27 pixels, whose count fluctuates by about 5 (0.02 % of A), and the bias
#: grid is spaced 0.1 % of the expected value.
PLANAR_MEASURED_CRITICAL_RTOL = 0.01

#: texval bench's regression rule per error metric, new <= old (1 + rel) +
#: abs, as the README documents it. Pinned here so that the rule cannot
#: change silently: tests/test_bench.py checks the limits just inside and
#: just outside them.
BENCH_METRIC_TOLERANCES = {
    "acne_rate": {"abs": 0.0005, "rel": 0.25},
    "leak_rate": {"abs": 0.001, "rel": 0.25},
    "boundary_error_px": {"abs": 0.05, "rel": 0.25},
    "light_bleeding_mean": {"abs": 0.0005, "rel": 0.25},
}

#: receiver_pixels and boundary_pixels recounted from the contract with
#: numpy: only pixels whose n.l or cone angle is within float rounding of
#: the threshold can differ (measured: none).
RECEIVER_COUNT_TOL_PX = 2

#: A frame's reported time against the wall time of the render() call that
#: made it (measured 0.97-0.99): the rest is Python around the passes.
#: Below half, the frame time leaves out most of the work or has the wrong
#: unit (seconds, or microseconds the other way round fail the upper bound).
TIMING_FRAME_MIN_SHARE = 0.5

#: texel_world recomputed from the reference's surface points and the light
#: geometry: measured within 1.3e-7 (the float32 texel width the lighting
#: pass writes). The fitted directional window's extremes lie where the
#: floor leaves the image, on the same pixel-centre rays in both renderers;
#: 1e-4 leaves room for another GPU's rounding and is below the map's
#: one-texel margin (2 / R = 2e-3 at 1024 texels).
TEXEL_WORLD_RTOL = 1e-4

#: `texval --help` in a fresh interpreter (best of three): measured 0.5 s
#: here (Python, typer and rich). Importing colour-science (2.8 s) or
#: matplotlib (about 1 s) at start-up would pass it.
HELP_MAX_S = 1.5

# -- pyrender (tests/test_pyrender.py) -------------------------------------
#: The required bounds for pyrender on the cube scenes at its defaults.
PYRENDER_ACNE_MAX = 0.05
PYRENDER_LEAK_MAX = 0.05
#: Share of receiver pixels where pyrender's V and moderngl's V (default settings) agree at 0.5.
PYRENDER_AGREE_MIN = 0.97
#: The extracted V against pyrender's shader evaluated in numpy from its own map (floor receivers):
#: 8-bit output bounds |dV| by about 0.01 at V = 0.5 (module docstring); a few pixels differ more
#: where a tap's compare is within float rounding of the stored depth.
PYRENDER_EMULATION_DV = 0.05
PYRENDER_EMULATION_SHARE = 0.99

# -- textured techniques in the rasterizer (tests/test_raster_maps.py) -----
#: Glossy shading against Mitsuba's direct integrator (pixel centres, delta
#: light: both sides compute the same closed form): mean relative error over
#: the plane's pixels (1-px silhouette excluded). Both sides evaluate the
#: BRDF in float32 (brdf.glsl matches Mitsuba's blendbsdf to ~1e-6,
#: tests/test_brdf.py) at positions that differ by the ray-vs-rasterized
#: float32 interpolation (~1e-7 relative) and look up the same bilinear
#: textures; measured mean 3e-7, max 2.3e-6 at 512 x 512 on llvmpipe.
#: 1e-4 leaves margin for other float32 rasterizers while catching any
#: modelling error (the old albedo * (1 - s) diffuse stand-in was off by
#: tens of percent near the highlight).
GLOSSY_MEAN_REL_TOL = 1e-4
#: Worst single pixel, same reasoning (measured 2.3e-6).
GLOSSY_MAX_REL_TOL = 1e-3
#: Diffuse shading (spot_cube) against Mitsuba direct, on lit pixels at least
#: 2 px from any shadow or silhouette edge (where shadow mapping itself
#: differs): same float32 closed form, measured median 2e-7, p99 1.3e-6.
DIFFUSE_P99_REL_TOL = 1e-4
#: Light-map values: kd / pi * E in float32 against float64; bilinear weights
#: and the uv recomputed from the float32 G-buffer position cost ~1e-6.
LIGHTMAP_REL_TOL = 1e-4

# -- GLSL BRDF against Mitsuba's (tests/test_brdf.py) ----------------------
#: The required bound: 1e-4 relative where the value is above 1e-6 absolute.
#: Both sides are float32; measured max relative error is about 1e-6 on
#: llvmpipe (see the report of this test).
BRDF_REL_TOL = 1e-4
BRDF_ABS_FLOOR = 1e-6

# -- reflection maps (tests/test_reflections.py) ---------------------------
#: the box method must beat the cube map by this factor (issue)
BOX_GAIN_MIN = 10.0
#: cube-map error change allowed between resolutions 256, 512, 1024 (issue)
CUBE_RESOLUTION_REL_TOL = 0.05

# -- shadow maps: filters, slope bias, predictions (tests/test_shadows_e2e.py, tests/test_sweep.py)
#: PCF and the 2 x 2 compare at twice the working bias on spot_cube (1024
#: texels): at least this many pixels with a fractional V (the soft edge;
#: the shadow edges are thousands of pixels long) ...
FILTER_FRACTIONAL_MIN_PX = 100
#: ... and acne within 1 %: filtered taps reach one to two texels away, so
#: twice the working bias keeps them acne-free except along grazing faces.
FILTER_ACNE_MAX = 0.01
#: Slope-scaled bias (4) and normal offset (2 texels) at constant bias 0 must
#: at least halve the acne of the plain map (about 0.5 there).
ACNE_REDUCTION_FACTOR = 0.5
#: The predicted acne curve against the measured one on grazing, largest
#: difference over 96 biases: the curve is exact for planar receivers
#: (tests/test_analytic_planes.py); grazing's cube and sphere are not
#: planar at their terminators (README: within 0.02 at every resolution).
PREDICTED_CURVE_MAX_GAP = 0.02
#: grazing at 256 texels: the acne floor from displaced shadow ends (README)
#: stays below this at the best bias (measured 0.002).
GRAZING_256_ACNE_FLOOR_MAX = 0.005
#: Measured and predicted critical bias agree within this factor (the
#: sweep's AGREEMENT_FACTOR, README).
PREDICTION_AGREEMENT = 2.0
#: A cached reference loads at least this many times faster than it renders
#: (measured 8-10x on a quiet machine, 4.4x with the 2 cores shared by five
#: processes: the render is Dr.Jit threads, the load one numpy read, so load
#: narrows the gap; 2x still tells a load from a render, whose Mitsuba start-up
#: alone costs more than the load).
CACHE_SPEEDUP_MIN = 2.0

# -- reflections through the command line (tests/test_reflect_cli.py) -----
#: reflect_room with box projection at 512 texels: box projection is exact
#: for a box room up to resolution (README: MAE 0.00045 at 512, parallax
#: under 0.05 degrees) ...
BOX_ROOM_MAE_MAX = 0.01
BOX_ROOM_PARALLAX_MAX_DEG = 0.5
#: ... and a plain cube map is off by parallax (README: MAE 0.101, mean
#: parallax 9.8 degrees).
CUBE_ROOM_MAE_MIN = 0.05
CUBE_ROOM_PARALLAX_MIN_DEG = 5.0

# -- radiance techniques end to end (tests/test_maps.py) -------------------
#: Negative control of the z-test: a raster 3 % too bright must be flagged
#: on at least half of the specular plane's pixels (README), or the test
#: lacks the power to see a real error of that size.
NEGATIVE_CONTROL_SHARE_MIN = 0.5
#: Alpha threshold 0 (no cut-out) must show as coverage error over at least
#: this share of the fence's silhouette: the gaps are about 30 % of it.
COVERAGE_SOLID_MIN = 0.2

# -- pyrender against moderngl (tests/test_pyrender.py) --------------------
#: Coverage from pyrender's pixel-centre SEG render against moderngl's
#: G-buffer: only silhouette pixels rounding differently may differ.
PYRENDER_COVERAGE_DIFF_MAX = 0.001
#: Positions from pyrender's depth buffer (24-bit, about 7e-6 m at 8 m, then
#: unprojected) against moderngl's float32 G-buffer.
PYRENDER_POSITION_TOL_M = 1e-3
#: Floor acne from the extracted V against pyrender's shader emulated in
#: numpy: the 8-bit V moves a handful of pixels across 0.5.
PYRENDER_EMULATION_ACNE_DIFF = 0.005
#: Pixels where pyrender and moderngl disagree that neither pyrender's acne,
#: moderngl's own error nor a nearby shadow edge explains: at most this share
#: plus this many pixels (texel-grid alignment at isolated pixels).
PYRENDER_UNEXPLAINED_SHARE = 0.01
PYRENDER_UNEXPLAINED_PX = 10

# -- opacity maps in the rasterizer (tests/test_raster_maps.py) ------------
#: Behind the fence (about 30 % gaps) with shadow alpha on, the lit share of
#: the receivers is the gap share seen through the slats' perspective.
FENCE_LIT_SHARE_RANGE = (0.15, 0.45)
#: With shadow alpha off the fence is a solid caster: only pixels past its
#: outline's texel edges stay lit.
FENCE_SOLID_LIT_MAX = 0.02
#: Per pixel, lit exactly where the ray to the light passes a gap, away from
#: the slat edges (opacity within 0.25 of the threshold); texel rounding
#: of the shadow map leaves a few per cent at most.
FENCE_GAP_AGREE_MIN = 0.98
#: Diffuse shading against Mitsuba direct, median relative error (measured
#: 2e-7; the p99 bound is DIFFUSE_P99_REL_TOL).
DIFFUSE_MEDIAN_REL_TOL = 1e-5

# -- the references of the radiance techniques (tests/test_reference_maps.py)
#: ray_intersect (the transparent path's layer loop) and ray_test may
#: disagree on a shadow ray grazing an edge: at most 0.1 % of pixels.
RAY_TEST_INTERSECT_DIFF_MAX = 1e-3
#: texval's direct estimator against Mitsuba's direct integrator, 64 spp
#: each, independent seeds: the Sidak z-test (alpha 0.01) flags at most 1 %
#: of the pixels, the mean absolute pixel difference is within 3 % of the
#: mean (64 spp leave about 1-2 % noise per pixel) and the image means within
#: 1 %.
ESTIMATORS_SIGNIFICANT_MAX = 0.01
ESTIMATORS_PIXEL_REL_DIFF_MAX = 0.03
ESTIMATORS_MEAN_REL_DIFF_MAX = 0.01
#: Transparent shadows behind the fence's interior pixels: lit pixels get
#: light (95 %), V* = 0 pixels almost none (90 % exactly zero: a pixel-centre
#: V* = 0 pixel may still catch a little light over its area at bilinear
#: alpha edges, at most 5 % of the lit level on average).
CUTOUT_LIT_SHARE_MIN = 0.95
CUTOUT_DARK_SHARE_MIN = 0.9
CUTOUT_DARK_LEVEL_MAX = 0.05
#: Baked irradiance against the closed form E = I cos / d^2: float32
#: camera-relative coordinates give about 1e-7 relative error in d.
BAKE_REL_TOL = 1e-4

# -- the mirror reference and the reflection maps (tests/test_reflections.py)
#: One bounce in an emissive room: the path-traced mirror value equals the
#: emission where the reflected ray lands, up to float32 (radiance 0-1).
MIRROR_ONE_BOUNCE_TOL = 1e-3
#: The reflected rays' hits lie on the room's walls (float32 intersection).
MIRROR_HIT_ON_WALL_TOL_M = 1e-3
#: Outside the mirror the view is the same emissive walls in both renderers:
#: textures sampled at the same points, float32.
EMISSIVE_REST_MAE_MAX = 1e-3
#: Box projection is exact for a box room: mean parallax error under this
#: (what is left is the map's texel quantisation of the direction).
BOX_PARALLAX_MAX_DEG = 0.05
#: The sphere map is regenerated from the cube map: away from its singular
#: rim the two images agree to this MAE, and their errors against the
#: reference to 10 %.
SPHERE_CUBE_MAE_MAX = 0.02
SPHERE_CUBE_ERROR_REL = 0.1
#: reflect_concave: a reflection map holds no mirror, so the error on
#: self-reflecting pixels exceeds the rest's by at least these factors
#: (box: 0.276 against 0.0007; cube: 0.273 against 0.021, README).
SELF_REFLECTION_BOX_RATIO = 10.0
SELF_REFLECTION_CUBE_RATIO = 2.0
#: 58 km out, the mirror error is that of the centred scene within 2 %
#: plus 1e-4 (both renderers are camera-relative).
REFLECT_FAR_REL = 0.02
REFLECT_FAR_ABS = 1e-4

#: The default bias axis's prediction, fitted from the reference's surface
#: points without GL, against a sweep unit's, fitted to the rasterizer's
#: G-buffer: the directional window's extremes and the texel widths agree
#: to float32 (texel_world within 1.3e-7), the rest is the same code.
PREDICTION_FIT_RTOL = 1e-3

# -- texval export -----------------------------------------------------------

#: view.json's matrices applied to the reference's primary hits (Mitsuba's
#: float32 camera-relative intersections: a float32 ulp of a 10 m distance is
#: 1e-6 m, about 1e-4 px at the library views' 512 px over 45 degrees, and
#: sensor.sample_ray's float32 film coordinates add as much) land on the pixel
#: centres; measured 1.5e-4 to 2.2e-4 px on three library cameras.
EXPORT_PIXEL_CENTRE_TOL_PX = 2e-3

# -- area lights --------------------------------------------------------------

#: Tessellated emitters against the exact shape (texval.scenes.area): a disk's
#: 256-gon has 0.99990 of the disk's area and its rim at most 7.5e-5 r inside
#: the circle; a sphere's 20480-face icosphere has 0.99970 of the area, its
#: faces at most 2.9e-4 r inside.
AREA_DISK_AREA_RATIO_MIN = 0.9998
AREA_SPHERE_AREA_RATIO_MIN = 0.9996
#: V* against its analytic value in the penumbra, z = (V* - V_exact) /
#: stderr: the error is estimated from 16 batches, so z follows about
#: Student's t with 15 degrees of freedom, P(|t_15| > 4) = 0.0012. At most
#: this share of penumbra pixels may lie beyond AREA_Z_FACTOR standard
#: errors ...
AREA_Z_FACTOR = 4.0
AREA_Z_MAX_SHARE = 0.01
#: ... and the mean squared error over the penumbra must be this close to
#: the mean reported variance (an honest error estimate: ratio 1; the
#: ratio estimator's own bias is O(1/N), far below its noise here).
AREA_MSE_RATIO_RANGE = (0.6, 1.6)
#: Where the estimate is exactly 0 or 1 (stderr 0: every sample agreed) the
#: light may still be cut by a sliver no stratum's sample fell into: with
#: 16 batches of 4 x 4 strata a strip of 5 % of the light escapes all 64
#: samples along its axis with probability 0.8^64 = 6e-7 per pixel.
AREA_EXACT_TOL = 0.05
#: The standard error against the spread of independent runs: the ratio of
#: the mean empirical variance (8 seeds) to the mean reported variance over
#: about a thousand penumbra pixels; its own sampling spread is about 10 %.
AREA_STDERR_RATIO_RANGE = (0.75, 1.33)
#: Radiance of an unoccluded diffuse floor under a rectangle light against
#: the closed-form irradiance: mean relative error over the floor (the
#: reference noise averages out to about 1e-3 over 4096 pixels; the pixel
#: average differs from the pixel-centre value by about 3e-5 relative).
AREA_RADIANCE_MEAN_REL_TOL = 5e-3
#: Share of pixels whose difference from a second method is significant
#: (Sidak z-test at 0.01: essentially none when the two agree).
AREA_SIGNIFICANT_MAX = 0.01

# -- receiver-plane and adaptive bias -------------------------------------------

#: On a planar receiver the plane's depth at a texel centre is what the depth
#: pass stored there; what remains of w_ref - w' is float32 arithmetic. The
#: plane's extrapolation over up to half a texel (the constant mode's w - w')
#: comes from screen-space derivatives of camera-relative float32 positions a
#: centimetre apart (receiver-plane) or from an unprojection and a ray-plane
#: intersection at 1 / cos(theta) amplification (adaptive): about 1e-4 to 1e-3
#: of the extrapolated depth. Measured 4e-4 (grazing), 6e-4 (spot_cube) and
#: 5.5e-4 (point_ring) at the 99.9th percentile, against this bound ...
PLANE_RESIDUAL_REL = 2e-3
#: ... plus FP32_POSITION_M (float32 on coordinates of a few metres) and four
#: steps of the stored depth.
FP32_POSITION_M = 2e-6
#: With PCF, taps next to a box's base fall on the box, not on the floor's
#: plane, and darken a sliver of floor beside each box (a limit of any
#: per-receiver plane): the acne_mean left must be below this share of the
#: constant mode's at the same bias (measured 1/440 at 1024 texels and 1/1500
#: at 2048 on grazing).
RECEIVER_PLANE_ACNE_MEAN_RATIO = 0.01

# -- area lights, the raster side (texval.techniques.area_shadow) ---------------

#: The local 10-90 % width 0.8 / |grad V| of a linear ramp 20 px wide is 16 px
#: exactly in its interior; a Gaussian of 1.5 px changes the slope only
#: within about 3 sigma of the ramp's ends, which the test leaves out, and
#: float64 central differences of a linear function are exact to ~1e-12.
AREA_RAMP_WIDTH_TOL_PX = 0.01
#: significant_share on V* = truth + noise with V = truth: the Sidak level
#: makes the family-wise rate (any pixel flagged) at most alpha = 0.05
#: (conservative: the noise is normal and the test is Student's t with 15
#: degrees of freedom). Over 400 trials the flagged count is binomial(400,
#: <= 0.05): mean <= 20, sd 4.4; at most 20 + 3 sd.
AREA_NOISE_TRIALS = 400
AREA_NOISE_FLAGGED_MAX = 33
#: ... and a V off by 8 standard errors is flagged at nearly every pixel
#: (the Sidak threshold over 1000 pixels is about t = 5.3 at 15 dof).
AREA_OFFSET_FLAGGED_MIN = 0.95
#: PCSS's penumbra across the edge of a plate parallel to a rect light and
#: the floor: the analytic full width w (d_r - d_b) / d_b (similar
#: triangles, d_b the plate's top face, which the map stores), measured by a
#: least-squares line through 0.1 < V < 0.9 on the floor. The grid of 8 x 8
#: filter taps makes V a staircase of 8 steps across the ramp, so the fitted
#: slope is off by up to about half a step over the fitted range; measured
#: +3.6 % at a 1024-texel map, 128 x 128 view.
AREA_PCSS_WIDTH_REL_TOL = 0.06
#: accumulate with 256 jittered light samples on the same plate: the average
#: of 256 binary maps is a 256-level ramp whose width is exact up to the
#: jitter of the samples' x coordinates (16 strata across: about 1/16/sqrt(12)
#: of a stratum in the mean) and the map's texels; measured -1.6 %.
AREA_ACCUMULATE_WIDTH_REL_TOL = 0.03
#: accumulate against the reference V* (area_soft at 96 x 96, 1024-texel map,
#: 64 reference samples): its visibility MAE fell with N (0.0275, 0.0124,
#: 0.0080, 0.0063, 0.0059 at N = 1, 4, 16, 64, 256) to a floor of the equal
#: weights and the constant bias; with the geometry weights and the
#: receiver-plane taps (the defaults) it is 0.0228, 0.0090, 0.0042, 0.0027,
#: 0.0023, down to the reference's own noise (its MAE floor sqrt(2/pi)
#: stderr is 0.0021; benchmarks/area_convergence.py --scenes area_soft
#: --view 96 --resolution 1024 --reference-samples 64 --maps 1,4,16,64,256).
#: At N = 64 it must be under this (the old floor's 1.6 x; the tight bounds are
#: test_area_convergence.py's).
AREA_ACCUMULATE_MAE_MAX = 0.01
#: A disk light over the same plate against the exact share of the disk on
#: the lit side of the edge's line (equal weights, as accumulate and PCSS
#: weigh the light), mean |V - V_exact| over the floor's penumbra pixels.
#: accumulate: 256 jittered points, of which the strata the cut line crosses
#: (about 16) each add up to 1/256 of error: at most 16/256/2 = 0.03, in the
#: mean a few 1e-3; measured 0.0047. PCSS: an 8 x 8 grid mapped onto the
#: disk is a staircase of unequal steps (about 1/8 of V each across the cut),
#: mean error about a sixth of a step; measured 0.020. About 2 x each:
AREA_DISK_ACCUMULATE_MAE_MAX = 0.01
AREA_DISK_PCSS_MAE_MAX = 0.035

#: The sweep's fractional keys (acne_mean, light_bleeding_mean, edge_mae) from one sort of the tap differences
#: against the same keys of a render at that bias: the same counts summed in another order, the row rounded to
#: 12 significant digits (the bias-mode, cascade and moment-map sweep axes). 1e-9 relative is far below one pixel's share (about 4e-6 at 512 x 512).
GRADED_SWEEP_REL = 1e-9

#: FLIP on crops with context (``flip_at``) against the whole image's map at the
#: same pixels. The values are FLIP's own to the last bit when the exposure range
#: is FLIP's; ours is computed in float32 as FLIP does but summed in another
#: order, which moves start and stop exposures by ~1e-7 and the values by less
#: than 1e-5 (measured 4e-7 max at 300 x 340). A crop with too little context is
#: off by 2e-3 (8 px) to 5e-2 (4 px).
FLIP_CROP_ABS = 1e-5

# -- the radiance split of an area light --------------------------------

#: U* (the V* estimator's samples as unshadowed radiance) against Lambert's
#: polygon formula on an unoccluded diffuse floor: mean relative error over
#: the 4096 pixels (per-pixel noise about 1e-3 relative at 256 samples,
#: averaging to ~2e-5; the stratified estimate is unbiased; float32
#: accumulation of 16 samples per lane ~1e-6). Measured 1.1e-5, with 0.07 %
#: of the pixels beyond 4 standard errors and mean z^2 1.17.
AREA_UNSHADOWED_MEAN_REL_TOL = 1e-3
#: The entry's split means against the same means recomputed from the
#: written float32 EXRs (V, V*, U, U* each rounded to float32, relative
#: 6e-8 each; a mean of products over thousands of pixels keeps that).
AREA_SPLIT_FLOAT32_REL_TOL = 1e-5
#: accumulate's U over 256 stratified points against U* (itself 256
#: samples): an exact U would give the shading part radiance_shading_noise
#: (sqrt(2/pi) V se(U*)); the raster's own 256-point estimate adds an
#: independent error of similar size (the same number of stratified points
#: on the same smooth integrand), so sqrt(2) times that, plus float32 GPU
#: shading (~1e-6 relative). Measured ratio 1.09 (1.41 at 64 points, 5.9
#: at 16, where the raster's own error dominates).
AREA_ACCUMULATE_SHADING_NOISE_RATIO = 2.0
#: A 1 cm x 1 cm light 1.8 m to 3.4 m from the floor points: the point
#: stand-in's relative error is O((0.005 / 1.8)^2) = 8e-6, and U*'s noise at
#: 64 samples on so flat an integrand is below that; GPU float32 shading and
#: interpolated positions add ~1e-5. Measured 3.2e-5 (the hard map's V
#: equals V* there: the visibility part is 0).
AREA_POINT_STAND_IN_REL_TOL = 1e-4
#: A per-tap difference w_ref - w' above this (metres) on grazing's lit floor is
#: a texel centre that holds another surface (a box beside its base), not the
#: floor's plane: the float32 residual there is 1e-5 m (measured: 0.1 % of the
#: floor's taps exceed it at 1024 texels, 0.04 % at 2048).
PLANE_TAP_MAX_M = 1e-3
#: RMS of the float32 residual of receiver-plane and adaptive on grazing's
#: floor, measured over predicted (residual_sigma): 1.05 / 1.22 at 1024 texels,
#: 1.05 / 1.14 at 2048 (receiver-plane / adaptive). Rounding models are
#: order-of-magnitude models (each rounding taken at half an ulp, operation
#: counts of a nominal interpolation and clip transform), so 1.5 x.
RESIDUAL_RMS_FACTOR = 1.5
#: ResidualPrediction with sigma -> 0 against the exact trapezoid of
#: AcnePrediction: the midpoint cells (RESIDUAL_CELLS = 8 per axis) with each
#: cell's spread as a normal; measured 1.1e-4 relative (critical bias) and
#: 1.2e-4 (rate) on random slopes.
RESIDUAL_CELL_REL = 0.01

#: Files from real exporters (three.js's GLTFExporter, trimesh) against their
#: TOML twin (tests/scenes/test_real_exporters.py): the glTF file stores
#: float32 vertices where the twin has float64 ones, a move of up to 2.4e-7 m
#: at these scenes' 2-4 m coordinates, about 2e-5 of a pixel at the 128 x 96
#: and 128 x 128 views: a pixel centre that close to a silhouette or shadow edge can flip
#: (it is a receiver, or lit, in one and not the other). One flip is allowed.
#: Measured: no pixel differs (every metric equal) in both tests.
REAL_EXPORTER_PIXEL_FLIPS = 1
#: One flipped pixel moves a rate k/n (acne: lit receivers away from edges;
#: leak: shadowed receivers) by at most 2/(n - 1). The smallest population at
#: these views is the trimesh scene's shadowed receivers, 238 (leak_rate
#: 2/238 = 0.0084; the three.js scene's: 4/439): 2/237 < 0.01.
REAL_EXPORTER_RATE_TOL = 0.01
#: boundary_error_px is a mean over boundary pixels (the test requires at
#: least REAL_EXPORTER_MIN_BOUNDARY_PIXELS): one flipped pixel, displaced by
#: under 2 px (the means here are under 1 px), moves it by under 2/75 px.
#: Measured: 142 boundary pixels (three.js scene), 76 (trimesh scene).
REAL_EXPORTER_MIN_BOUNDARY_PIXELS = 75
REAL_EXPORTER_BOUNDARY_TOL_PX = 0.03
# -- moment maps where no caster is (tests/rasterized/test_moments.py) ----------

#: A texel that no caster covers holds the clear value, the moments of the far
#: plane z = 1 (the prefilter averages equal values, and its weights sum to 1
#: in float32): float32 rounding of values up to e^(2 c+) = e^80 only.
MOMENT_CLEAR_REL_TOL = 1e-5
#: Share of receiver pixels with V < 0.5 against the reference's share with
#: V* = 0 on a plate over a floor that casts nothing (the plate's shadow is
#: 3-6 % of the receivers at 128 x 96): the moment filters' upper bounds are lit
#: where the plate covers less than about 85 % of the prefilter's footprint,
#: which shrinks the shadow by about one prefilter sigma (1 texel of a 512
#: map, a fraction of a pixel) along its edge. Measured: VSM 0.0044 below the
#: reference (spot), EVSM 0.0015, MSM 0.0003. A clear value that is not the
#: far plane's shadows the uncovered floor, most of the receivers; a map with
#: no shadow at all is 0.033 off at least.
MOMENT_UNCOVERED_V_SHARE_TOL = 0.01

# -- reported standard errors against the spread of runs (tests/reference/test_stderr_spread.py)

#: Independent runs (disjoint seeds) per estimate.
STDERR_RUNS = 8
#: The runs' sample variance (STDERR_RUNS - 1 = 7 degrees of freedom per pixel: relative sd sqrt(2 / 7) = 0.53)
#: averaged over the pixels, against the mean reported variance of the mean (8 x 3 = 24 or 8 x 15 = 120
#: degrees of freedom per pixel: its spread is smaller). Over a few hundred effectively independent pixels the
#: ratio's own sd is a few per cent, so the range is several sd wide; an error reported x2 or x0.5 gives a
#: ratio of 0.25 or 4.
STDERR_SPREAD_RATIO_RANGE = (0.75, 1.33)
#: A mean absolute error against what the reported standard errors predict (E|N(0, s^2)| = s sqrt(2 / pi)): a
#: first moment, whose relative spread per pixel (0.75) is below a variance's, averaged over the runs and
#: pixels; the shapes of the estimators' errors are near-normal (16 batches, stratified samples), not exactly. A
#: standard error reported x2 or x0.5 gives 0.5 or 2.
NOISE_MAE_RATIO_RANGE = (0.8, 1.25)
# -- accumulate and PCSS converging to V* (tests/techniques/area_shadow/test_area_convergence.py) --------------

#: accumulate on the plate scene (1024-texel maps, 64 jittered points, 128 x 128 view) against the traced sum
#: over the same points with its own weights: the maps differ from the traced segments only where a point's
#: ray passes within a texel (about 2 mm) of the plate's edge, a few pixels per point; measured mean 0.00059
#: (geometry) and 0.00060 (equal) over 6656 penumbra pixels. 2.5 x:
AREA_WEIGHTS_OWN_MAE_MAX = 0.0015
#: ... and against the other weighting's sum: the two sums differ by 0.0033 in the mean there (G = 9 / d^4
#: varies by about 10 % across the 0.8 x 0.6 m light seen from the floor); measured 0.0037 and 0.0038.
AREA_WEIGHTS_OTHER_MAE_MIN = 0.0025
#: area_cube at 64 x 64, 64 maps of 1024 texels, bias 0.02, V* at 256 samples: the constant bias alone
#: (--accumulate-receiver-plane off) leaves a signed error of -0.0043 (acne of single maps on receivers lit
#: at grazing angles); with the receiver-plane taps (accumulate's default) -0.00013, and adaptive the same
#: (the cube and floor are flat facets). The bounds sit between, 2 x from each side:
AREA_CONSTANT_BIAS_SIGNED_MIN = 0.002
AREA_PLANE_BIAS_SIGNED_MAX = 0.001
#: PCSS (64 maps' view, 1024 texels) under --bias-mode constant (its tap-ray plane rule): acne rate measured
#: 0.0040; receiver-plane 0.00036 (the test asks for at most a quarter). Half the measured:
AREA_PCSS_CONSTANT_ACNE_MIN = 0.002
#: MAE / reference noise MAE of accumulate at 64 maps (64 x 64 views, 1024-texel maps, V* at 256 samples):
#: measured 2.0 (area_soft) and 2.4 (area_cube); the raster's own sampling error at 64 jittered points is
#: still part of it (it is 1.2 and 1.5 at 256 maps). The old accumulation (equal weights, constant bias)
#: measured 6.7 and 14.2 there. Between, closer to the new:
AREA_CONVERGENCE_FAST_RATIO_MAX = 3.5
#: The requirement at 256 maps (128 x 128 views, 2048-texel maps, V* at 256 samples): within 3 x the
#: reference's noise MAE.
AREA_CONVERGENCE_RATIO_MAX = 3.0
#: Generated scenes, a uniform scale of the whole world by 2^-3 or 2^3 (bias scaled with it, point and spot
#: intensities by s^2): every shadow rate within this of the unscaled scene's. A power of two scales every float
#: exactly (positions, depths, the fitted clip planes, the area lights' sample points), and each pipeline divides
#: lengths by lengths, so nothing but a constant hidden in world units can move a pixel: measured difference 0 on
#: 52 drawn scenes (12 of the default run's derandomised draws, 40 random ones). Any pixel that flips moves a
#: rate by at least 1/192 on these views of at most 16 x 12 pixels, so there is no noise floor to allow for.
GENERATED_SCALE_RATE_TOL = 0.0

# -- statistical and measured tolerances of tests outside the renderer comparisons (each test names its constant)

#: Area-light sampling (tests/scenes/test_area_lights.py), 4096 samples of a 64 x 64 jittered grid: the sample
#: mean lies within this of the light's centre (metres). iid samples would put it within about 1/sqrt(N) = 1.6 %
#: of the light's extent (1 m at most here); a stratified mean is closer (N^-3/4): measured 3e-5..8e-5 m. A
#: sampler that favours one side of the light misses by a share of its size.
AREA_SAMPLE_MEAN_ATOL_M = 0.01
#: The same samples' second moments against the uniform shape's (rect: Var s = w^2 / 12; disk: E[rho^2] =
#: r^2 / 2; sphere: E[x_i^2] = r^2 / 3), relative. Measured 1.6e-5 (rect), 2.2e-4 (disk), 5.8e-4 (sphere); a
#: disk sampled uniformly in the radius (not in its square) is 33 % off, a rect sampled on its half 75 %.
AREA_SAMPLE_MOMENT_REL = 0.02
#: Shirley-Chiu's concentric map (tests/scenes/test_area_lights.py): the share of 200,000 independent uniform
#: points mapped inside radius 1/2 against its area share 1/4. Binomial sd sqrt(0.25 * 0.75 / 200000) =
#: 0.00097, so this is 5 sd; measured 0.00046. The radial map r = u (not area-preserving) gives 0.5.
CONCENTRIC_AREA_SHARE_ABS = 0.005

#: The hand-built glTF spot_cube against the TOML one through texval compare (tests/scenes/test_gltf.py): the
#: glTF file stores float32 vertices where the TOML scene keeps float64, which can move a surface across a
#: handful of pixel centres. Measured identical (186,938 receivers, acne 0.000366, leak 0.00236, boundary
#: 0.109 px); these admit 20 receiver pixels, 1e-4 of the rates and 0.01 px of boundary error.
GLTF_TWIN_RECEIVER_PIXELS = 20
GLTF_TWIN_RATE_ABS = 1e-4
GLTF_TWIN_BOUNDARY_PX = 0.01

#: The variance estimate of a K = 32-pass reference (tests/compare/test_noise.py): unbiased, so its mean over
#: 10^4 pixels per channel is within about 1 % of the truth (relative sd per pixel sqrt(2 / (K - 1)) = 0.25,
#: over 10^4 pixels 0.25 %); the same bound holds the mean standard error (noise_level), half a variance's
#: relative error. 10 % is many sd for this one seeded draw; a variance of the passes not divided by K is 32x.
NOISE_VARIANCE_MEAN_REL = 0.1
#: The median per-pixel |var / true var - 1|: for a chi-square with K - 1 = 31 dof, near-normal with sd 0.25,
#: the median absolute deviation is 0.67 sd = 0.17.
NOISE_VARIANCE_MEDIAN_ABS = 0.25
#: The family-wise rate at which the true image is flagged over 400 independent draws: alpha = 0.05 plus 3
#: binomial sd (sqrt(0.05 * 0.95 / 400) = 0.011).
NOISE_FAMILY_RATE_MAX = 0.05 + 3 * 0.011

#: The Dr.Jit transparent-direct estimator against the numpy one it replaced, 64 spp each on fence 80 pixels wide
#: (tests/reference/test_direct_estimator.py): the two means of the lit pixels, and the per-channel means of the
#: veil scene, agree within this relative share (each a mean of thousands of independent 64-spp pixels, whose
#: standard error is well under 1 %); an estimator that loses the opacity's weight is off by the veil's opacity.
DIRECT_ESTIMATOR_MEAN_REL = 0.01
#: ... and the same pixels are dark (V = 0) in both on at least this share: the slats' edges fall on pixel
#: centres where a 64-sample estimate can be 0 in one and not in the other.
DIRECT_ESTIMATOR_SAME_DARK_MIN = 0.97
#: texval's area-light radiance against Mitsuba's direct integrator, 16 spp x 8 passes each
#: (tests/reference/test_area_reference.py): the whole-image means agree within this relative share (each
#: image's mean has a standard error far below it; the per-pixel agreement is the significance test's).
AREA_RADIANCE_MITSUBA_MEAN_REL = 0.01

#: Monte Carlo estimate of the GGX lobe's directional albedo from 2304 cosine-weighted samples
#: (tests/rasterized/test_brdf.py): standard error about 0.0012, so this is 5 standard errors.
GGX_ALBEDO_MC_ABS = 0.006

#: PCSS's blocker search on the parallel plate (tests/techniques/area_shadow/test_area_shadow.py): the median
#: mean blocker depth is the plate's top face, 1.49 m from the light, within half the plate's 0.02 m thickness
#: (a search that averaged in the bottom face or the floor would leave it).
AREA_PCSS_BLOCKER_DEPTH_ABS_M = 0.01

#: grazing's constant-bias prediction against t tan(theta) / 2 with t the median texel width
#: (tests/techniques/shadow_map/test_bias_modes.py): the texel width varies across the floor, so the prediction
#: (of each pixel's own texel) and the median's formula differ by up to this relative share.
GRAZING_CONSTANT_PREDICTION_REL = 0.15

#: VSM's umbra against the Chebyshev bound of one caster depth (tests/techniques/shadow_map/test_moment_maps.py):
#: measured 1.1e-5 (spot), 2e-7 (directional) and 1.0e-3 (point: the cube map's moments are blurred per face and
#: looked up bilinearly across faces). The bound without the variance floor is 0 in the umbra.
VSM_UMBRA_BOUND_ATOL = 2e-3

#: The one depth pass (tests/rasterized/test_depth_pass.py), maps of 64 texels on spot_cube, point_ring, outdoor
#: (3 cascades) and fence: share of the map that casters cover, a precondition (measured 0.44..0.88).
DEPTH_PASS_COVERED_MIN = 0.3
#: Share of the covered texels that front-face culling moves back (the lit floor and the boxes' lit sides go),
#: that back-face culling leaves as they are, and that a slope bias of 4 moves back: measured 1.0 for every map
#: kind; the margin allows for texels where two faces meet. A pass that ignores the cull mode or the slope bias
#: moves none.
DEPTH_PASS_MOVED_SHARE_MIN = 0.99
#: A moved first moment (z in [0, 1], float32: rounding 6e-8) moves by a caster's depth range, far above this.
DEPTH_PASS_MOMENT_EPS = 1e-6
#: Share of fence's 64-texel spot map that the alpha test of the casters opens (the fence's gaps): measured
#: 0.0176 with the plain and the moment maps; 0 without the test.
DEPTH_PASS_ALPHA_MOVED_MIN = 0.01

#: outdoor under one 2048-texel map at bias 0.05 (tests/techniques/shadow_map/test_cascades.py), the premise
#: that one map fails there: texels of about a quarter metre at the receivers, acne above 25 % and leaks above
#: 40 % (the README's table: acne 0.327, leak 0.488); four cascades of 1024 then resolve the near field.
OUTDOOR_ONE_MAP_TEXEL_RANGE_M = (0.2, 0.35)
OUTDOOR_ONE_MAP_ACNE_MIN = 0.25
OUTDOOR_ONE_MAP_LEAK_MIN = 0.40
#: grazing at a twentieth of constant's critical bias t tan(theta) / 2 (tests/techniques/shadow_map/test_bias_modes.py):
#: the stored depth of a texel lies above the receiver on about half of it, so a constant bias that small
#: self-shadows a large share of the lit receivers (pcf3: acne_rate and acne_mean); the receiver modes clear it.
GRAZING_UNDERBIASED_ACNE_MIN = 0.3
#: spot_cube at 2048 texels and bias 0.0112, where none and pcf3 tie on every thresholded metric
#: (tests/compare/test_shadow_grading.py): pcf3's edge_mae and edge_flip are below this share of none's
#: (the README's table: 0.025 / 0.054 = 0.46 and 0.07 / 0.19 = 0.37).
PCF_EDGE_GRADE_RATIO_MAX = 0.75
#: A plate over a floor that casts nothing, moment filters at 512 texels and bias 0.02
#: (tests/rasterized/test_moments.py): the floor is acne-free (measured 0.0 for vsm, evsm and msm with spot,
#: directional and point lights); a clear value that is not the far plane's shadows the uncovered floor.
MOMENT_UNCOVERED_ACNE_MAX = 0.02
#: three.js's peer in the furnace (tests/techniques/ibl/test_ibl_threejs.py): MeshStandardMaterial at metalness 1
#: and white has F0 = F90 = 1, so its single-scattering split sum E_ss plus Fdez-Aguera's multiple-scattering term
#: (1 - E_ss) is exactly 1 inside walls of radiance 1, whatever three's DFG fit; PMREM of a uniform float cube is
#: uniform to float rounding (measured: |image - 1| <= 6e-8 at alpha 0.3).
THREE_FURNACE_ABS = 1e-4
#: The same furnace against Mitsuba: per N.V bin, three's mean excess over the reference equals the term texval
#: predicts, mean(1 - A(N.V, alpha)), within 5 standard errors of the bin's reference mean plus this share of the
#: term (three's own E_ss is its analytic DFG fit, not the table A: the compensation then differs by
#: A - E_ss_three, a few per cent of the term).
THREE_MULTISCATTER_REL = 0.1

#: Babylon's peer in the furnace (tests/techniques/ibl/test_ibl_babylon.py): PBRMaterial at metallic 1 and white
#: multiplies the prefiltered radiance by LUT.y and, with energy conservation, by 1 / LUT.y, so inside walls of radiance
#: 1 its image is 1 whatever its LUT; HDRFiltering of a uniform half-float cube is uniform (measured: |image - 1| <= 6e-8
#: at alpha 0.1, 1.2e-7 at 0.6).
BABYLON_FURNACE_ABS = 1e-4
#: Babylon's default environment-BRDF LUT (a 256 x 256 RGBD 8-bit PNG, expanded to half float) against the
#: height-correlated GGX albedo by 64 x 64-node quadrature, at every 8th texel: measured max 0.013, mean 0.003 (the
#: 8-bit RGBD quantisation; the largest at the first N.V column, where the albedo falls fastest).
BABYLON_LUT_ABS = 0.02
#: The LUT minus format 1's separable-Smith DFG table at the first N.V column (N.V 0.018) and perceptual roughness
#: above 0.85 is at least this (measured 0.25 to 0.31): Babylon's Smith form, not its sampling, is the difference.
BABYLON_SMITH_GRAZING_MIN = 0.15
#: The furnace per N.V bin: Babylon's image without energy conservation minus Mitsuba's, against A_hc - A (height-
#: correlated minus separable albedo), beside 5 standard errors; and Babylon's compensation term, image with minus
#: without, against mean(1 - A_hc). What is left is the LUT's 8-bit quantisation and bilinear lookup (BABYLON_LUT_ABS)
#: averaged over a bin, and Babylon's alphaG = roughness^2 + 0.0005 (measured at 32 x 32, 16-texel faces, alpha 0.1 and
#: 0.6: the excess within 0.0057 of A_hc - A, the term within 0.0053 of 1 - A_hc).
BABYLON_NO_MS_ABS = 0.012
#: compare --backend babylon on the furnace at alpha 0.3: the entry's multiscatter_mae (Babylon's measured term, on
#: the eroded receiver mask) against mean(1 - A_hc) over every sphere pixel (N.V analytic): the mask's erosion leaves
#: out the silhouette, where the term is largest (measured 1.6 % below).
BABYLON_ENTRY_TERM_REL = 0.12

# -- Babylon.js's reflections (tests/rasterized/test_babylon.py) -------------
#: Babylon's ReflectionProbe + StandardMaterial mirror against texval's
#: moderngl cube map of the same capture point, at the same face size: both
#: sample a float cube bilinearly along r (Babylon's probe is half float,
#: RGBA16F, a relative rounding of 5e-4); what differs is texel-level
#: filtering at face seams and the mirror's silhouette pixels (measured
#: 0.0018 cube, 0.0013 box on reflect_room at 128 x 128 with 128-texel
#: faces), far below the parallax error of a plain cube map (about 0.1).
BABYLON_MIRROR_VS_MODERNGL_MAE = 0.01
#: Babylon's own invertZ in a right-handed scene mirrors the reflection in z:
#: measured MAE 0.20 against moderngl's cube on reflect_room (0.002 with the
#: correction); the test requires at least this much, so that it notices
#: when a Babylon release changes the rule.
BABYLON_INVERT_Z_MAE_MIN = 0.05
#: Babylon's CascadedShadowGenerator (4 cascades) against its plain ShadowGenerator on outdoor at 128 x 96 and 1024
#: texels, each at its better Babylon bias of 5e-4 and 2e-3, graded against the reference: measured acne + leak 0.54
#: against 0.80 (the near cascade's texels are 0.09 m against 0.60 m, and its bias in metres 8x smaller at the same
#: setting). The test requires cascades to win by this margin, and their median texel to be this many times smaller.
BABYLON_CASCADE_GAIN_MIN = 0.1
BABYLON_CASCADE_TEXEL_RATIO_MIN = 3.0
#: Babylon's PCSS on spot_cube's spot light with Babylon's default frustum (48 x 48 view, 512 texels): measured leak
#: 0.067 (PCF 0.156); with the fitted frustum its shadows fade to V > 0.45 everywhere, a leak of about 1.
BABYLON_PCSS_DEFAULT_FRUSTUM_LEAK_MAX = 0.3

# -- image-based lighting of lit surroundings ---------------------------------------
#: (tests/reference/test_lit_surroundings.py) z of the difference between the image means of the lit-surroundings
#: reference and a second method (Mitsuba's path(3) - path(2), or direct without lights), each mean over 2304 pixels
#: of independent estimates: |z| beyond this is a bias, not noise (about 6e-7 two-sided for a normal z; the
#: variances are estimated with 7 degrees of freedom per pixel, which summed over the pixels is nearly exact).
LIT_SURROUNDINGS_MEAN_Z = 5.0
#: (tests/techniques/ibl/test_ibl_lit.py) a sphere of radius 0.15 at the centre of a 4 m room of diffuse walls lit by
#: a point light: the ball's mean lobe radiance over the lit capture against its mean lit-surroundings reference
#: (measured 2.5 % low: parallax of radius / wall distance = 0.075 and the 64-texel capture); a capture without its
#: lights loses most of the radiance, a reference with the ball's own direct light gains more than its whole value.
IBL_LIT_MEAN_REL = 0.05
#: ... the capture_error is the reference's noise at 256 spp (measured 1.1 x reference_noise): at most this factor ...
IBL_LIT_NOISE_FACTOR = 1.6
#: ... and few pixels differ significantly (measured 0.024: the parallax at the brightest wall patch).
IBL_LIT_SIGNIFICANT_MAX = 0.08
