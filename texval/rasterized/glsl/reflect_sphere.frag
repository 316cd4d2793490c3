#version 430
// Builds a sphere map for the current view from the cube map: texel (s, t)
// holds the environment in the direction it encodes, the reflection of the
// eye-space view vector (0, 0, 1) off an orthographically seen mirror sphere
// of normal n = (x, y, sqrt(1 - x^2 - y^2)), x = 2s - 1, y = 2t - 1:
// r = 2 nz n - (0, 0, 1). Outside the disc nz = 0, so r = (0, 0, -1): the
// rim's value, which keeps bilinear filtering at the rim clean.
uniform samplerCube env_cube;
uniform mat3 eye_to_world;   // rotation of the current camera, eye -> world
uniform float size;          // sphere-map side in texels
layout(location = 0) out vec4 o_color;
void main() {
    vec2 st = gl_FragCoord.xy / size;
    vec2 xy = 2.0 * st - 1.0;
    float nz = sqrt(max(0.0, 1.0 - dot(xy, xy)));
    vec3 r = vec3(2.0 * nz * xy, 2.0 * nz * nz - 1.0);
    o_color = vec4(texture(env_cube, eye_to_world * normalize(r)).rgb, 1.0);
}
