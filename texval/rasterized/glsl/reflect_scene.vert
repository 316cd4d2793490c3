#version 430
// Reflection mapping: camera (or cube-face) transform of camera-relative
// float32 positions; passes position, interpolated normal and uv on.
in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
uniform mat4 view_proj;
out vec3 v_pos;
out vec3 v_normal;
out vec2 v_uv;
void main() {
    v_pos = in_pos;
    v_normal = in_normal;
    v_uv = in_uv;
    gl_Position = view_proj * vec4(in_pos, 1.0);
}
