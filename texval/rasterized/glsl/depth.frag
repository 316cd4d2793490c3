#version 430
// Depth pass. Spot and directional maps keep the rasterized depth (slope bias
// through glPolygonOffset). A point light's cube map stores the Euclidean
// distance divided by `far`, with the polygon-offset slope term added here
// because writing gl_FragDepth bypasses glPolygonOffset.
// Casters with an opacity map are alpha-tested when `use_opacity_tex` is set
// (the renderer sets it only with ShadowMapConfig.shadow_alpha): discarded
// where the opacity at (u, 1 - v) is below `alpha_threshold`.
in vec3 v_pos;
in vec2 v_uv;
uniform bool use_opacity_tex;
uniform sampler2D opacity_tex;
uniform float alpha_threshold;
#if LIGHT_TYPE == 2
uniform vec3 light_pos;
uniform float far;
uniform float slope_bias;
#endif
void main() {
#if LIGHT_TYPE == 2
    // derivatives first, in uniform control flow (before any discard)
    float d = length(v_pos - light_pos) / far;
    float m = max(abs(dFdx(d)), abs(dFdy(d)));
#endif
    if (use_opacity_tex && texture(opacity_tex, vec2(v_uv.x, 1.0 - v_uv.y)).r < alpha_threshold) discard;
#if LIGHT_TYPE == 2
    gl_FragDepth = clamp(d + slope_bias * m, 0.0, 1.0);
#endif
}
