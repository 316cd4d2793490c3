// The scene format's `glossy` BRDF, as Mitsuba 3 evaluates it.
//
// This file is a snippet to paste after the `#version` line of a shader
// (it has no `#version` of its own and no entry point).
//
//   f = (1 - s) * albedo / pi + s * f_ggx
//
// which is exactly what texval.reference.convert hands to Mitsuba: a
// `blendbsdf` (weight s) of `diffuse` (reflectance albedo) and
// `roughconductor` (distribution ggx, isotropic alpha, material "none", so
// the Fresnel factor is 1). Mitsuba's pieces (src/bsdfs/blendbsdf.cpp,
// diffuse.cpp, roughconductor.cpp, include/mitsuba/render/microfacet.h):
//
//   D(m)     = 1 / (pi a^2 ((m_x^2 + m_y^2) / a^2 + m_z^2)^2)      (GGX)
//              set to 0 where D * cos(theta_m) <= 1e-20
//   G1(v, m) = 2 / (1 + sqrt(1 + a^2 tan^2(theta_v)))                (GGX Smith)
//              = 1 at normal incidence, 0 where dot(v, m) * cos(theta_v) <= 0
//   G        = G1(wi, m) G1(wo, m)                   (separable, uncorrelated)
//   f_ggx    = D(m) G / (4 cos(theta_i) cos(theta_o)),  m = normalize(wi + wo)
//
// and everything is 0 unless both cos(theta_i) > 0 and cos(theta_o) > 0.
//
// The value returned is f itself, NOT f * cos(theta_o) (Mitsuba's
// BSDF::eval returns f * cos(theta_o)).
//
// Numerics: the tangential parts (m_x^2 + m_y^2, sin^2 of a direction) are
// taken from |n x v|^2 rather than 1 - cos^2, so that a narrow lobe
// (alpha 0.05) keeps float32 relative precision near its peak, as in
// Mitsuba's local-frame formula.
//
// n      unit shading normal
// wi     unit direction towards the viewer (Mitsuba's si.wi), same space as n
// wo     unit direction towards the light, same space as n
// albedo diffuse reflectance (linear RGB)
// s      specular weight in [0, 1]
// alpha  GGX roughness (alpha) in (0, 1]

#ifndef TEXVAL_BRDF_GLSL
#define TEXVAL_BRDF_GLSL

const float TEXVAL_INV_PI = 0.31830988618379067;
const float TEXVAL_PI = 3.14159265358979324;

// GGX normal distribution D(m) for a unit half vector m; cos_m = dot(n, m),
// sin2_m = |n x m|^2.
float ggx_D(float cos_m, float sin2_m, float alpha)
{
    float a2 = alpha * alpha;
    float t = sin2_m / a2 + cos_m * cos_m;
    float d = 1.0 / (TEXVAL_PI * a2 * (t * t));
    return (d * cos_m > 1e-20) ? d : 0.0;
}

// Mitsuba's GGX Smith masking G1(v, m): 2 / (1 + sqrt(1 + alpha^2 tan^2)).
float ggx_smith_g1(float cos_v, float sin2_v, float v_dot_m, float alpha)
{
    float xy_alpha_2 = alpha * alpha * sin2_v;
    float tan_theta_alpha_2 = xy_alpha_2 / (cos_v * cos_v);
    float g = 2.0 / (1.0 + sqrt(1.0 + tan_theta_alpha_2));
    if (xy_alpha_2 == 0.0)
        g = 1.0;
    if (v_dot_m * cos_v <= 0.0)
        g = 0.0;
    return g;
}

vec3 glossy_brdf(vec3 n, vec3 wi, vec3 wo, vec3 albedo, float s, float alpha)
{
    float cos_i = dot(n, wi);
    float cos_o = dot(n, wo);
    if (!(cos_i > 0.0 && cos_o > 0.0))
        return vec3(0.0);

    vec3 diffuse = albedo * TEXVAL_INV_PI;

    vec3 m = normalize(wi + wo);
    vec3 cm = cross(n, m);
    float D = ggx_D(dot(n, m), dot(cm, cm), alpha);
    float spec = 0.0;
    if (D != 0.0) {
        vec3 ci = cross(n, wi);
        vec3 co = cross(n, wo);
        float G = ggx_smith_g1(cos_i, dot(ci, ci), dot(wi, m), alpha)
                * ggx_smith_g1(cos_o, dot(co, co), dot(wo, m), alpha);
        spec = D * G / (4.0 * cos_i * cos_o);
    }
    return (1.0 - s) * diffuse + vec3(s * spec);
}

#endif
