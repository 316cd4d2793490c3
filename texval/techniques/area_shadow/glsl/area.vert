#version 430
// The forward renderer's scene.vert (texval/rasterized/glsl), here because a
// registered program takes both shaders from one package: camera-relative float32
// positions; gl_Position is invariant, so the depth pre-pass and the blended
// accumulation passes of area.frag produce the same depths.
in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
uniform mat4 view_proj;
out vec3 v_pos;
out vec3 v_normal;
out vec2 v_uv;
invariant gl_Position;
void main() {
    v_pos = in_pos;
    v_normal = in_normal;
    v_uv = in_uv;
    gl_Position = view_proj * vec4(in_pos, 1.0);
}
