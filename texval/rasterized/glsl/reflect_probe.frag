#version 430
// Test probe: samples a cube map along the directions stored in a float
// texture, one per output pixel (texval.rasterized.reflections.lookup_cube).
uniform sampler2D dirs;
uniform samplerCube cube;
layout(location = 0) out vec4 o_color;
void main() {
    o_color = texture(cube, texelFetch(dirs, ivec2(gl_FragCoord.xy), 0).xyz);
}
