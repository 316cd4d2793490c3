"""Depth bias that follows the receiver: ``constant``, ``receiver-plane`` and ``adaptive``.

``config.bias_mode`` chooses what each shadow-map tap compares against its
stored depth w'_i. A tap is lit when ``w_ref_i - w'_i <= bias`` (the
constant ``bias`` in metres as always), and the lighting pass's per-tap
output (``TAPS_OUT``, read by the sweep) is ``w_ref_i - w'_i``. So the
sweep's one-pass bias axis works unchanged for every mode: the taps'
reference depths do not depend on the bias.

``constant``
    w_ref_i = w, the receiver's own light-space depth (the seed's rule).
``receiver-plane`` (Isidoro 2006; Schueler 2006)
    w_ref_i is the depth of the receiver's plane at tap i's texel centre
    c_i. The plane is the rasterized triangle's own: the screen-space
    derivatives dp/dx, dp/dy of the receiver point lie in it. Through the
    chain rule they give the Jacobian J of the map coordinates (u, v) with
    respect to the screen (x, y) and the derivatives of s, where s = 1/w for
    a spot map (1/w, not w, is affine in (u, v) over a plane for a
    perspective projection) and s = w for a directional map. Then
    ds/d(u, v) = J^-T (ds/dx, ds/dy), and s_i = s + ds/d(u,v) . (c_i - uv).
    That is exact on a planar receiver, so the sub-texel slope error
    t tan(theta) / 2 that a constant bias must cover is gone. The plane is
    evaluated at the texel centre, not at uv plus the tap offset, because
    the stored depth was rasterized at the centre. Why derivatives rather
    than the interpolated normal: the derivatives give the plane of the
    triangle that was rasterized into the map, which is exact on flat
    facets even where the mesh has smooth shading normals; the normal
    version is the adaptive mode below. Cube maps: Euclidean depth is not
    affine in face coordinates, so w_ref_i is the exact intersection of
    the triangle's plane (normal cross(dp/dx, dp/dy)) with the ray from the
    light through the tap's texel centre. For a tap past a face edge, that
    is the centre on the fragment's face grid, extended beyond the face.
``adaptive`` (Dou, Yan, Kerzner, Dong and Dachsbacher 2014, JCGT 3(4))
    Per tap: the light ray through the texel centre c_i (unprojected with
    the inverse light view-projection; from the light for a spot, along the
    light's direction for a directional light) meets the receiver's tangent
    plane (point p, *interpolated* normal). The depth of that point is
    w_ref_i, and ``bias`` is Dou et al.'s small constant. Compared with
    receiver-plane, it differs only where the shading normal differs from
    the triangle's (smooth meshes). Cube maps: as for receiver-plane, with
    the tangent plane.

Degenerate cases (fall back to w_ref = w, the constant bias alone)
    The plane edge-on to the light: ``|n . l| < bias_plane_min_cos``
    (default 1e-3, within 0.06 degrees of grazing), where the plane's depth
    at a texel centre goes to infinity. Degenerate screen derivatives, the
    triangle edge-on to the camera: ``|dp/dx x dp/dy| <
    DERIVATIVE_MIN_SIN |dp/dx| |dp/dy|``, or J singular (receiver-plane).
    Rays through texel centres nearly parallel to the plane are treated the
    same way (adaptive, and cube maps).

Supported filters: ``none``, ``pcf3``, ``pcf5`` and ``hw``, and the area
lights' ``pcss`` and ``accumulate``, whose shader
(``texval/techniques/area_shadow/glsl/area.frag``, a spot map per light
point) includes the same snippet and compares each tap with the plane at
the centre of the texel it reads. For ``hw`` the
2 x 2 bilinear compare is then done by hand, each texel against the plane
at its centre, because the sampler's compare takes one reference for all
four. ``depth-bilinear`` and the moment maps compare no texel, so they have
no per-tap reference and refuse the other modes.
"""

from __future__ import annotations

import numpy as np

#: BIAS_MODE define of each ``config.bias_mode`` (bias_modes.glsl).
BIAS_MODE_CODES = {"constant": 0, "receiver-plane": 1, "adaptive": 2}
#: Relative size of dp/dx x dp/dy below which screen derivatives are degenerate.
DERIVATIVE_MIN_SIN = 1e-6


def bias_uniforms(lv, config) -> dict:
    """Uniforms of bias_modes.glsl for map ``lv`` (empty for ``constant``)."""
    if config.bias_mode == "constant":
        return {}
    out = {"bias_plane_min_cos": float(config.bias_plane_min_cos), "derivative_min_sin": DERIVATIVE_MIN_SIN}
    if lv.type != "point":
        out["light_vp_inv"] = np.linalg.inv(lv.view_proj[0]).T.astype(np.float32)
    return out
