#version 430
// Light-mapped shading from the camera: radiance = kd(u, v) / pi * E(u, v),
// E the baked irradiance (W/m^2) sampled at (u, 1 - v) with the sampler's
// filter (nearest or bilinear, clamp-to-edge, chosen by the renderer) and kd
// the diffuse reflectance: the albedo of a diffuse material, the Lambertian
// lobe (1 - s) * albedo of a glossy one (s a uniform or the specular map).
// Objects without a light map are drawn for occlusion only and write 0
// (alpha 0: the mask). Opacity maps are alpha-tested at `alpha_threshold`.
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;
uniform bool use_lightmap;
uniform sampler2D lightmap;
uniform vec3 albedo;
uniform bool use_albedo_tex;
uniform sampler2D albedo_tex;
uniform bool glossy;
uniform float specular;
uniform bool use_specular_tex;
uniform sampler2D specular_tex;
uniform bool use_opacity_tex;
uniform sampler2D opacity_tex;
uniform float alpha_threshold;
layout(location = 0) out vec4 o_color;  // radiance, mask
const float PI = 3.14159265358979323846;
void main() {
    vec2 st = vec2(v_uv.x, 1.0 - v_uv.y);
    if (use_opacity_tex && texture(opacity_tex, st).r < alpha_threshold) discard;
    if (!use_lightmap) {
        o_color = vec4(0.0);
        return;
    }
    vec3 kd = use_albedo_tex ? texture(albedo_tex, st).rgb : albedo;
    if (glossy) kd *= 1.0 - (use_specular_tex ? texture(specular_tex, st).r : specular);
    vec3 E = texture(lightmap, st).rgb;
    o_color = vec4(kd / PI * E, 1.0);
}
