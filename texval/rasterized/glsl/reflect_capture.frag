#version 430
// Environment pass (cube-map faces): the radiance a non-mirror surface sends
// toward the capture point. Emissive: its radiance (texture or constant), on
// the front side only (Mitsuba's area emitter); diffuse and glossy: albedo
// times the uniform `ambient` (texval passes 0: unlit, black). Mirror
// objects are never drawn here.
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
uniform vec3 emission;
uniform bool use_emission_tex;
uniform sampler2D emission_tex;
uniform vec3 albedo;
uniform bool use_albedo_tex;
uniform sampler2D albedo_tex;
uniform float ambient;
layout(location = 0) out vec4 o_color;
void main() {
    // texture row 0 is v = 1 (scene format): GL's t = 1 - v
    vec2 tc = vec2(v_uv.x, 1.0 - v_uv.y);
    vec3 e = use_emission_tex ? texture(emission_tex, tc).rgb : emission;
    vec3 a = use_albedo_tex ? texture(albedo_tex, tc).rgb : albedo;
    o_color = vec4((gl_FrontFacing ? e : vec3(0.0)) + a * ambient, 1.0);
}
