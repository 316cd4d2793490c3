// Bias that follows the receiver (texval.rasterized.bias_modes
// documents the choices). BIAS_MODE (a define): 0 constant, 1 receiver-plane
// (Isidoro 2006; Schuler 2006), 2 adaptive (Dou et al. 2014). Each tap i
// compares the depth of a plane through the receiver at the tap's texel
// centre, w_ref_i, against its stored depth w'_i: lit when
// w_ref_i - w'_i <= bias (constant: w_ref_i = w). Pasted into light.frag
// after its depth helpers (to_w, light_depth), and into the area lights'
// area.frag (texval.techniques.area_shadow). Every number is a uniform.
uniform mat4 light_vp_inv;          // spot / directional: clip -> camera-relative world
uniform float bias_plane_min_cos;   // |n . l| below this: the plane is edge-on to the light
uniform float derivative_min_sin;   // sin(dpdx, dpdy) below this: screen derivatives degenerate

vec3 bm_p;      // the receiver point (after the normal offset)
vec3 bm_n;      // the plane's normal
bool bm_ok;     // false: no usable plane, w_ref = w (the constant bias alone)
vec2 bm_uv;     // 2D maps: the receiver's map coordinates
float bm_s;     // 2D maps, receiver-plane: s = 1/w (spot) or w (directional) at the receiver
vec2 bm_grad;   // 2D maps, receiver-plane: ds / d(u, v)

// Per fragment: p the receiver, n_interp its interpolated normal, l the unit
// vector toward the light, dpdx / dpdy the screen-space derivatives of p.
void bias_setup(vec3 p, vec3 n_interp, vec3 l, vec3 dpdx, vec3 dpdy) {
    bm_p = p;
    vec3 c = cross(dpdx, dpdy);
    float lc = length(c);
    bool deriv_ok = lc > derivative_min_sin * length(dpdx) * length(dpdy);
#if BIAS_MODE == 1
    // the triangle's own plane, from the screen-space derivatives
    bm_n = deriv_ok ? c / lc : n_interp;
    bm_ok = deriv_ok && abs(dot(bm_n, l)) >= bias_plane_min_cos;
#else
    bm_n = n_interp;
    bm_ok = abs(dot(bm_n, l)) >= bias_plane_min_cos;
#endif
#if LIGHT_TYPE != 2
    vec4 c0 = light_vp * vec4(p, 1.0);
    bm_uv = c0.xy / c0.w * 0.5 + 0.5;
  #if BIAS_MODE == 1
    // Isidoro's receiver-plane gradient: (du, dv, ds) along x and y through
    // the chain rule, then ds/d(u,v) = J^-T (ds/dx, ds/dy). s = 1/w is
    // affine in (u, v) over a plane for a perspective map, s = w for an
    // orthographic one, so the plane's s at another texel is exact.
    vec4 cx = light_vp * vec4(dpdx, 0.0);
    vec4 cy = light_vp * vec4(dpdy, 0.0);
    vec2 ux = 0.5 * (cx.xy * c0.w - c0.xy * cx.w) / (c0.w * c0.w);
    vec2 uy = 0.5 * (cy.xy * c0.w - c0.xy * cy.w) / (c0.w * c0.w);
    float w0 = light_depth(p);
    float wx = light_depth(p + dpdx) - w0;  // exact: w is linear in p
    float wy = light_depth(p + dpdy) - w0;
#if LIGHT_TYPE == 0
    bm_s = 1.0 / w0;
    float sx = -wx / (w0 * w0);
    float sy = -wy / (w0 * w0);
#else
    bm_s = w0;
    float sx = wx;
    float sy = wy;
#endif
    float det = ux.x * uy.y - uy.x * ux.y;
    bm_ok = bm_ok && abs(det) > 0.0;
    bm_grad = bm_ok ? vec2(uy.y * sx - ux.y * sy, -uy.x * sx + ux.x * sy) / det : vec2(0.0);
  #endif
#endif
}

#if LIGHT_TYPE != 2
// w_ref at the texel centre c (map coordinates in [0, 1]); w the receiver's own depth.
float tap_reference(vec2 c, float w) {
    if (!bm_ok) return w;
  #if BIAS_MODE == 1
    float s = bm_s + dot(bm_grad, c - bm_uv);
    #if LIGHT_TYPE == 0
    return 1.0 / s;
    #else
    return s;
    #endif
  #else
    // Dou et al.: the light ray through the texel centre meets the tangent plane
    vec2 ndc = c * 2.0 - 1.0;
    #if LIGHT_TYPE == 0
    vec4 q = light_vp_inv * vec4(ndc, 0.0, 1.0);
    vec3 o = light_pos;
    vec3 d = normalize(q.xyz / q.w - light_pos);
    #else
    vec4 q = light_vp_inv * vec4(ndc, -1.0, 1.0);
    vec3 o = q.xyz / q.w;
    vec3 d = light_axis;
    #endif
    float nd = dot(bm_n, d);
    if (abs(nd) < bias_plane_min_cos) return w;
    float t = dot(bm_n, bm_p - o) / nd;
    return light_depth(o + t * d);
  #endif
}
#else
// Cube maps: w_ref along the direction D of the tap's texel centre: the
// Euclidean distance from the light to the plane along D (exact for the plane;
// receiver-plane takes the triangle's plane, adaptive the tangent plane).
float tap_reference_dir(vec3 D, float w) {
    if (!bm_ok) return w;
    vec3 dh = normalize(D);
    float nd = dot(bm_n, dh);
    if (abs(nd) < bias_plane_min_cos) return w;
    return dot(bm_n, bm_p - light_pos) / nd;
}
// The texel centre, on the fragment's face grid, of face coordinates f in [-1, 1]^2.
vec3 texel_centre_dir(vec2 f, vec3 major, vec3 t1, vec3 t2) {
    vec2 c = (floor((f * 0.5 + 0.5) * resolution) + 0.5) / resolution * 2.0 - 1.0;
    return major + c.x * t1 + c.y * t2;
}
#endif
