"""Every tolerance the renderer-vs-reference tests use, with its justification.

Kept in one module so that a change of tolerance is one visible diff.
"""

#: Camera agreement: both renderers put the surface at a pixel centre on the
#: same ray; GL interpolates camera-relative float32 positions, Mitsuba
#: intersects float32 triangles. Measured 6e-6 m on spot_cube; the issue's
#: bound is 1e-4 m.
POSITION_TOL_M = 1e-4

#: Shadow quality at 2048 texels with a working bias (issue 2).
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
#: untranslated scene (issue 2).
FAR_RATE_TOL = 0.005

#: Cube-map seams: the error rate within SEAM_BAND_TEXELS of a face edge may
#: exceed the rate elsewhere by at most this factor (plus SEAM_ABS_SLACK, so
#: that a handful of pixels in a small band cannot fail the test).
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
