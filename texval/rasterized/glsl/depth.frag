#version 430
// Depth pass. Spot and directional maps keep the rasterized depth (slope bias
// through glPolygonOffset). A point light's cube map stores the Euclidean
// distance divided by `far`, with the polygon-offset slope term added here
// because writing gl_FragDepth bypasses glPolygonOffset.
// Casters with an opacity map are alpha-tested when `use_opacity_tex` is set
// (the renderer sets it only with ShadowMapConfig.shadow_alpha): discarded
// where the opacity at (u, 1 - v) is below `alpha_threshold`.
// With MOMENTS defined (moment shadow maps) the pass also writes the
// moments of the normalized linear depth z = (w - near) / (far - near) of the
// nearest caster to colour target 0 (moments.glsl, MOMENT_KIND).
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
#ifdef MOMENTS
//#include "moments.glsl"
#if LIGHT_TYPE != 2
uniform vec3 light_pos;   // spot, camera-relative
uniform float far;
#endif
uniform vec3 light_axis;  // spot axis or directional light direction
uniform float near;
layout(location = 0) out vec4 o_moments;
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
#ifdef MOMENTS
#if LIGHT_TYPE == 0
    float w = dot(v_pos - light_pos, light_axis);
#elif LIGHT_TYPE == 1
    float w = dot(v_pos, light_axis);
#else
    float w = length(v_pos - light_pos);
#endif
    o_moments = depth_moments(clamp((w - near) / (far - near), 0.0, 1.0));
#endif
}
