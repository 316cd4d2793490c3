#version 430
// Shadow lookup and unshadowed radiance for one light.
// Defines: LIGHT_TYPE (0 spot, 1 directional, 2 point), FILTER (0 none,
// 1 pcf, 2 hw, 3 depth-bilinear, 4 moment map with MOMENT_KIND 1 vsm, 2 evsm,
// 3 msm: moments.glsl), PCF_K (kernel side), BIAS_MODE (0 constant,
// 1 receiver-plane, 2 adaptive: bias_modes.glsl). Every technique
// parameter is a uniform; nothing is hidden here.
// Radiance: diffuse materials f = albedo / pi; glossy materials the format's
// BRDF (brdf.glsl, pasted in by the renderer at the include line below) with
// the specular weight s a uniform or the first channel of the specular map,
// and GGX alpha `roughness`. Materials with an opacity map are alpha-tested
// (discard where opacity < alpha_threshold), as in the G-buffer pass.
// The view direction of the glossy BRDF is toward `eye` (the camera, at the
// origin of camera-relative space, or a cube-map capture point).
// Outputs: V, w, w', texel width at location 0 and the unshadowed radiance at
// location 1; with TAPS_OUT the per-tap depth differences instead of the
// radiance; with SHADED_OUT only (V * radiance, 0) at location 0, for
// multipass lighting that adds the lights up with blending.
// With GBUFFER_OUT also the camera G-buffer of gbuffer.frag at locations 2-4
// (position, normal and object id, emitted radiance: the same values), so a
// frame whose first light's map does not depend on the G-buffer draws the
// camera's geometry once for both.
//#include "brdf.glsl"
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;

uniform mat4 light_vp;       // spot / directional: camera-relative world -> clip
uniform vec3 light_pos;      // spot / point, camera-relative
uniform vec3 light_axis;     // spot axis, or the directional light's direction
uniform vec3 light_rgb;      // W/sr (spot, point) or W/m^2 (directional)
uniform float cos_cutoff;    // spot
uniform float near;
uniform float far;
uniform float tan_half;      // spot: tan(cutoff); point: 1
uniform float window;        // directional: map width in metres
uniform float resolution;    // texels
uniform float bias;          // metres of light-space depth
uniform float normal_offset; // texels
uniform vec3 albedo;
uniform bool use_albedo_tex;
uniform sampler2D albedo_tex;
uniform bool glossy;         // material: the glossy BRDF (else Lambertian)
uniform float specular;      // glossy weight s when there is no specular map
uniform bool use_specular_tex;
uniform sampler2D specular_tex;
uniform float roughness;     // GGX alpha
uniform bool use_opacity_tex;
uniform sampler2D opacity_tex;
uniform float alpha_threshold;
uniform vec3 eye;            // camera-relative viewer position
uniform bool shadowed;       // false: the light casts no shadows (V = 1)

#if LIGHT_TYPE == 2
uniform samplerCube depth_nearest;
uniform samplerCube depth_linear;
#else
uniform sampler2D depth_nearest;
uniform sampler2D depth_linear;
uniform sampler2DShadow depth_compare;
#endif

#if FILTER == 4
// moment shadow maps: the prefiltered moments, sampled bilinearly
//#include "moments.glsl"
#if LIGHT_TYPE == 2
uniform samplerCube moment_cube;
#else
uniform sampler2D moment_map;
#endif
#endif

#ifdef SHADED_OUT
layout(location = 0) out vec4 o_shaded;   // V * radiance, 0
#else
layout(location = 0) out vec4 o_shadow;   // V, w, w' (nearest texel), texel width
#endif
#ifdef GBUFFER_OUT
uniform int object_id;
uniform vec3 emission;
uniform bool use_emission_tex;
uniform sampler2D emission_tex;
layout(location = 2) out vec4 o_pos;
layout(location = 3) out vec4 o_normal;
layout(location = 4) out vec4 o_emit;
#endif
#ifdef TAPS_OUT
// TAPS_OUT = number of vec4 targets for the taps: ceil(NTAPS / 4), at most 7 (pcf5 needs 25 slots)
layout(location = 1) out vec4 o_taps[TAPS_OUT];
#elif !defined(SHADED_OUT)
layout(location = 1) out vec4 o_radiance; // unshadowed radiance, cube face
#endif

const float PI = 3.14159265358979323846;

#ifdef CASCADES
#if FILTER == 1
  #define NTAPS_C (PCF_K * PCF_K)
#else
  #define NTAPS_C 1
#endif
//#include "cascades.glsl"
#endif

// window depth z in [0, 1] -> light-space depth w (metres), and back
float to_w(float z) {
#if LIGHT_TYPE == 0
    float ndc = 2.0 * z - 1.0;
    return 2.0 * far * near / ((far + near) - ndc * (far - near));
#elif LIGHT_TYPE == 1
    return near + z * (far - near);
#else
    return z * far;
#endif
}
float from_w(float w) {
#if LIGHT_TYPE == 0
    float ndc = (far + near) / (far - near) - 2.0 * far * near / ((far - near) * w);
    return clamp(0.5 * ndc + 0.5, 0.0, 1.0);
#elif LIGHT_TYPE == 1
    return clamp((w - near) / (far - near), 0.0, 1.0);
#else
    return clamp(w / far, 0.0, 1.0);
#endif
}

float light_depth(vec3 p) {
#if LIGHT_TYPE == 0
    return dot(p - light_pos, light_axis);
#elif LIGHT_TYPE == 1
    return dot(p, light_axis);
#else
    return length(p - light_pos);
#endif
}

float texel_world(vec3 p) {
#if LIGHT_TYPE == 0
    return 2.0 * dot(p - light_pos, light_axis) * tan_half / resolution;
#elif LIGHT_TYPE == 1
  #ifdef CASCADES
    return cascade_window[cascade_of(p)] / resolution;
  #else
    return window / resolution;
  #endif
#else
    vec3 d = abs(p - light_pos);
    return 2.0 * max(d.x, max(d.y, d.z)) * tan_half / resolution;
#endif
}

// Major axis (signed unit vector), two face tangents, and d scaled onto the unit cube.
vec3 face_basis(vec3 d, out vec3 major, out vec3 t1, out vec3 t2) {
    vec3 a = abs(d);
    float m = max(a.x, max(a.y, a.z));
    major = (a.x == m) ? vec3(sign(d.x), 0, 0) : ((a.y == m) ? vec3(0, sign(d.y), 0) : vec3(0, 0, sign(d.z)));
    t1 = (a.x == m) ? vec3(0, 1, 0) : vec3(1, 0, 0);
    t2 = cross(major, t1);
    return d / m;
}

int cube_face(vec3 d) {
    vec3 a = abs(d);
    if (a.x >= a.y && a.x >= a.z) return d.x < 0.0 ? 1 : 0;
    if (a.y >= a.z) return d.y < 0.0 ? 3 : 2;
    return d.z < 0.0 ? 5 : 4;
}

#ifndef BIAS_MODE
#define BIAS_MODE 0
#endif
#if BIAS_MODE != 0
//#include "bias_modes.glsl"
#endif

void main() {
    vec3 n = normalize(v_normal);
    vec3 l;
    float dist2 = 1.0;
#if LIGHT_TYPE == 1
    l = -light_axis;
#else
    vec3 tl = light_pos - v_pos;
    dist2 = dot(tl, tl);
    l = tl / sqrt(dist2);
#endif
    float cosn = dot(n, l);
    float sin_theta = sqrt(max(0.0, 1.0 - cosn * cosn));
    vec3 p = v_pos + n * (normal_offset * texel_world(v_pos) * sin_theta);
    float w = light_depth(p);
#if BIAS_MODE != 0
    // the receiver's plane, from derivatives taken here in uniform control flow
    bias_setup(p, n, l, dFdx(p), dFdy(p));
#endif
    float V;
    float w_stored;
    float face = -1.0;
#if FILTER == 1
  #define NTAPS (PCF_K * PCF_K)
#else
  #define NTAPS 1
#endif
    // taps[i] = w - w'_i: tap i is lit when taps[i] <= bias. The sweep reads
    // these back (TAPS_OUT) and evaluates every bias from them; `precise`
    // keeps the subtraction identical in both program variants.
    precise float taps[NTAPS];
#if LIGHT_TYPE == 2
    vec3 dir = p - light_pos;
    face = float(cube_face(dir));
    w_stored = to_w(texture(depth_nearest, dir).r);
  #if FILTER == 0 && BIAS_MODE == 0
    taps[0] = w - w_stored;
  #elif FILTER == 0
    vec3 major, t1, t2;
    vec3 dn = face_basis(dir, major, t1, t2);
    taps[0] = tap_reference_dir(texel_centre_dir(vec2(dot(dn, t1), dot(dn, t2)), major, t1, t2), w) - w_stored;
  #elif FILTER == 1
    vec3 major, t1, t2;
    vec3 dn = face_basis(dir, major, t1, t2);
    float step_ = 2.0 / resolution;
    for (int i = 0; i < PCF_K; ++i)
        for (int j = 0; j < PCF_K; ++j) {
            vec3 d = dn + (float(i - PCF_K / 2) * step_) * t1 + (float(j - PCF_K / 2) * step_) * t2;
    #if BIAS_MODE == 0
            taps[i * PCF_K + j] = w - to_w(texture(depth_nearest, d).r);
    #else
            // a tap past the face edge takes the plane at its texel centre on this face's grid
            vec2 fd = vec2(dot(dn, t1), dot(dn, t2)) + vec2(float(i - PCF_K / 2), float(j - PCF_K / 2)) * step_;
            taps[i * PCF_K + j] = tap_reference_dir(texel_centre_dir(fd, major, t1, t2), w) - to_w(texture(depth_nearest, d).r);
    #endif
        }
  #elif FILTER == 2
    // The 2 x 2 bilinear compare, done by hand: Mesa llvmpipe 22.3 ignores
    // the compare mode of cube-map samplers (samplerCubeShadow returns the
    // stored depth). Four nearest fetches at the texel centres around the
    // lookup, addressed by direction (so they cross face edges), weighted
    // bilinearly: what the hardware compare computes within a face.
    vec3 major, t1, t2;
    vec3 dn = face_basis(dir, major, t1, t2);
    vec2 f = (vec2(dot(dn, t1), dot(dn, t2)) * 0.5 + 0.5) * resolution - 0.5;
    vec2 b = floor(f);
    vec2 fr = f - b;
    V = 0.0;
    for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j) {
            vec2 c = (b + vec2(i, j) + 0.5) / resolution * 2.0 - 1.0;
            vec3 d = major + c.x * t1 + c.y * t2;
    #if BIAS_MODE == 0
            float lit = (w - to_w(texture(depth_nearest, d).r) <= bias) ? 1.0 : 0.0;
    #else
            float lit = (tap_reference_dir(d, w) - to_w(texture(depth_nearest, d).r) <= bias) ? 1.0 : 0.0;
    #endif
            V += lit * (i == 1 ? fr.x : 1.0 - fr.x) * (j == 1 ? fr.y : 1.0 - fr.y);
        }
    taps[0] = w - w_stored;
  #elif FILTER == 4
    V = moment_visibility(texture(moment_cube, dir), clamp((w - bias - near) / (far - near), 0.0, 1.0));
    taps[0] = w - w_stored;
  #else
    taps[0] = w - to_w(texture(depth_linear, dir).r);
  #endif
#elif defined(CASCADES)
    // cascaded maps (directional): the receiver's cascade by view depth, and
    // the last cascade_blend of its range cross-faded into the next one
    int ck = cascade_of(v_pos);
    cascade_taps(ck, p, w, taps, V, w_stored);
    face = float(ck);
    float c_lo = cascade_split[ck], c_hi = cascade_split[ck + 1];
    float c_start = c_hi - cascade_blend * (c_hi - c_lo);
    float vd = dot(v_pos, view_forward);
    if (ck + 1 < CASCADES && cascade_blend > 0.0 && vd > c_start) {
        float tn[NTAPS];
        float Vn, wn;
        cascade_taps(ck + 1, p, w, tn, Vn, wn);
        V = mix(V, Vn, (vd - c_start) / (c_hi - c_start));
    }
#else
    vec4 clip = light_vp * vec4(p, 1.0);
    vec2 uv = clip.xy / clip.w * 0.5 + 0.5;
    ivec2 texel = ivec2(floor(uv * resolution));
    int R = int(resolution);
    bool inside = all(greaterThanEqual(texel, ivec2(0))) && all(lessThan(texel, ivec2(R)));
    // outside the map there is no shadow information: lit (taps = -inf)
    w_stored = inside ? to_w(texelFetch(depth_nearest, texel, 0).r) : 1.0 / 0.0;
  #if FILTER == 0 && BIAS_MODE == 0
    taps[0] = w - w_stored;
  #elif FILTER == 0
    taps[0] = tap_reference((vec2(texel) + 0.5) / resolution, w) - w_stored;
  #elif FILTER == 1
    for (int i = 0; i < PCF_K; ++i)
        for (int j = 0; j < PCF_K; ++j) {
            ivec2 t = clamp(texel + ivec2(i - PCF_K / 2, j - PCF_K / 2), ivec2(0), ivec2(R - 1));
    #if BIAS_MODE == 0
            taps[i * PCF_K + j] = inside ? w - to_w(texelFetch(depth_nearest, t, 0).r) : -1.0 / 0.0;
    #else
            taps[i * PCF_K + j] = inside ? tap_reference((vec2(t) + 0.5) / resolution, w) - to_w(texelFetch(depth_nearest, t, 0).r) : -1.0 / 0.0;
    #endif
        }
  #elif FILTER == 2 && BIAS_MODE == 0
    V = inside ? texture(depth_compare, vec3(uv, from_w(w - bias))) : 1.0;
    taps[0] = w - w_stored;
  #elif FILTER == 2
    // the 2 x 2 bilinear compare by hand, each texel against the plane at its centre
    vec2 f2 = uv * resolution - 0.5;
    vec2 b2 = floor(f2);
    vec2 fr2 = f2 - b2;
    V = 0.0;
    for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j) {
            ivec2 t = clamp(ivec2(b2) + ivec2(i, j), ivec2(0), ivec2(R - 1));
            float lit = (tap_reference((vec2(t) + 0.5) / resolution, w) - to_w(texelFetch(depth_nearest, t, 0).r) <= bias) ? 1.0 : 0.0;
            V += lit * (i == 1 ? fr2.x : 1.0 - fr2.x) * (j == 1 ? fr2.y : 1.0 - fr2.y);
        }
    V = inside ? V : 1.0;
    taps[0] = w - w_stored;
  #elif FILTER == 4
    V = inside ? moment_visibility(texture(moment_map, uv), clamp((w - bias - near) / (far - near), 0.0, 1.0)) : 1.0;
    taps[0] = w - w_stored;
  #else
    taps[0] = inside ? w - to_w(texture(depth_linear, uv).r) : -1.0 / 0.0;
  #endif
#endif
#if FILTER != 2 && FILTER != 4 && !defined(CASCADES)
    float lit_taps = 0.0;
    for (int i = 0; i < NTAPS; ++i) lit_taps += (taps[i] <= bias) ? 1.0 : 0.0;
    V = lit_taps / float(NTAPS);
#endif
    if (!shadowed) V = 1.0;
    vec2 st = vec2(v_uv.x, 1.0 - v_uv.y);
    // the alpha test last: every derivative above is taken in uniform control flow
    if (use_opacity_tex && texture(opacity_tex, st).r < alpha_threshold) discard;
#ifdef GBUFFER_OUT
    o_pos = vec4(v_pos, 1.0);
    o_normal = vec4(normalize(v_normal), float(object_id + 1));
    vec3 emitted = use_emission_tex ? texture(emission_tex, st).rgb : emission;
    o_emit = vec4(gl_FrontFacing ? emitted : vec3(0.0), 1.0);
#endif
#ifdef TAPS_OUT
    o_shadow = vec4(V, w, w_stored, texel_world(v_pos));
    for (int i = 0; i < 4 * TAPS_OUT; ++i) o_taps[i / 4][i % 4] = (i < NTAPS) ? taps[min(i, NTAPS - 1)] : 0.0;
#else
    vec3 alb = use_albedo_tex ? texture(albedo_tex, st).rgb : albedo;
    float e = max(cosn, 0.0);
#if LIGHT_TYPE != 1
    e /= dist2;
#endif
#if LIGHT_TYPE == 0
    if (dot(-l, light_axis) < cos_cutoff) e = 0.0;
#endif
    vec3 fr_brdf = alb / PI;
    if (glossy) {
        float s = use_specular_tex ? texture(specular_tex, st).r : specular;
        fr_brdf = glossy_brdf(n, normalize(eye - v_pos), l, alb, s, roughness);
    }
#ifdef SHADED_OUT
    o_shaded = vec4(V * fr_brdf * light_rgb * e, 0.0);
#else
    o_shadow = vec4(V, w, w_stored, texel_world(v_pos));
    o_radiance = vec4(fr_brdf * light_rgb * e, face);
#endif
#endif
}
