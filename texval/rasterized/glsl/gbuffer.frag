#version 430
// G-buffer: camera-relative position, normal, object id, emitted radiance.
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
uniform int object_id;
uniform vec3 emission;
uniform bool use_emission_tex;
uniform sampler2D emission_tex;
layout(location = 0) out vec4 o_pos;
layout(location = 1) out vec4 o_normal;
layout(location = 2) out vec4 o_emit;
void main() {
    o_pos = vec4(v_pos, 1.0);
    o_normal = vec4(normalize(v_normal), float(object_id + 1));
    vec3 e = use_emission_tex ? texture(emission_tex, vec2(v_uv.x, 1.0 - v_uv.y)).rgb : emission;
    o_emit = vec4(gl_FrontFacing ? e : vec3(0.0), 1.0);
}
