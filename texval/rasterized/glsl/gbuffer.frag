#version 430
// G-buffer: camera-relative position, normal, object id, emitted radiance.
// Materials with an opacity map are alpha-tested: the fragment is discarded
// where the opacity, sampled at (u, 1 - v), is below `alpha_threshold`.
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
uniform int object_id;
uniform vec3 emission;
uniform bool use_emission_tex;
uniform sampler2D emission_tex;
uniform bool use_opacity_tex;
uniform sampler2D opacity_tex;
uniform float alpha_threshold;
layout(location = 0) out vec4 o_pos;
layout(location = 1) out vec4 o_normal;
layout(location = 2) out vec4 o_emit;
void main() {
    vec2 st = vec2(v_uv.x, 1.0 - v_uv.y);
    if (use_opacity_tex && texture(opacity_tex, st).r < alpha_threshold) discard;
    o_pos = vec4(v_pos, 1.0);
    o_normal = vec4(normalize(v_normal), float(object_id + 1));
    vec3 e = use_emission_tex ? texture(emission_tex, st).rgb : emission;
    o_emit = vec4(gl_FrontFacing ? e : vec3(0.0), 1.0);
}
