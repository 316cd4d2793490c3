#version 430
// Shadows of an area light (rect or disk) from perspective depth maps whose
// apex lies on the light's plane and whose axis is the light's normal
// (texval.techniques.area_shadow.passes fits them). Every number is a
// uniform; the tap offsets come from Python (the pattern is a setting).
// Defines:
//   MODE 0: percentage-closer soft shadows (Fernando 2005) from the map at
//           the light's centre. (1) Blocker search: N_BLOCKER taps, the
//           light's shape projected through the receiver onto the search
//           plane (depth `near`, the nearest caster): each tap is the point
//           at that depth on the segment from the receiver to a point on the
//           light; a tap whose stored depth is nearer than the receiver by
//           more than `bias` is a blocker. No blocker: V = 1. (2) Penumbra
//           estimate: the same construction at the blockers' mean depth w_b
//           (the similar triangles of Fernando: the kernel is the light's
//           shape scaled by (w_r - w_b) / w_b, seen from the receiver).
//           (3) PCF: N_FILTER taps of that kernel, each lit when
//           w_r - w' <= bias. With receiver_plane, w_r of each tap is the
//           receiver plane's depth along the tap's ray (tap_depth).
//           Output: (V, w_r, w_b or -1, blocker taps).
//   MODE 1: one term of `accumulate`: the map of one point on the light,
//           nearest compare (PCF_K 1) or PCF_K x PCF_K texels; output
//           (weight * V, 0, 0, 0) for additive blending.
//           With WEIGHTS 1 (geometry) each term is weighted by the point's
//           geometry term G = cos(theta_l) cos(theta_r) / d^2 toward the
//           receiver, V*'s own weight: output weight * (G V, G, V, 0), and
//           V = sum G V / sum G (the equal-weight mean where sum G = 0);
//           WEIGHTS 0: output weight * (V, 0, V, 0), the plain mean.
//   MODE 2: depth only (the pre-pass of the blended accumulation).
//   BIAS_MODE (1 receiver-plane, 2 adaptive; texval.rasterized.bias_modes,
//   glsl/bias_modes.glsl of texval.rasterized): each tap compares the depth
//   of the receiver's plane at its texel's centre (the map is a spot map,
//   LIGHT_TYPE 0) instead of w (MODE 0: instead of tap_depth); a reference
//   behind the apex (the plane turned away along that ray) falls back to w.
// A tap outside the map sees no caster (lit, no blocker). Materials with an
// opacity map are alpha-tested as in the other passes.
in vec3 v_pos;
in vec3 v_normal;
in vec2 v_uv;

uniform mat4 light_vp;        // camera-relative world -> clip of the map
uniform vec3 light_pos;       // the map's apex, camera-relative
uniform vec3 light_axis;      // the light's emitting normal (the map's axis)
uniform vec3 light_x;         // the light's local x and y (tap offsets are along them)
uniform vec3 light_y;
uniform vec3 light_centre;    // the light's centre, camera-relative (MODE 0's taps are around it)
uniform float near;
uniform float far;
uniform float tan_half;       // tan of half the map's field of view
uniform float resolution;     // texels
uniform float bias;           // metres of light-space depth
uniform float normal_offset;  // texels
uniform float weight;         // MODE 1: 1 / N
uniform bool receiver_plane;  // MODE 0: each tap against the receiver's plane along its ray (else the receiver's depth)
uniform float tap_ray_min_cos; // MODE 0, tap_depth: |cos| between the tap's ray and the plane below which w is used
uniform sampler2D depth_nearest;
uniform bool use_opacity_tex;
uniform sampler2D opacity_tex;
uniform float alpha_threshold;
#if MODE == 0
uniform vec2 blocker_offsets[N_BLOCKER];  // metres along light_x, light_y from the centre
uniform vec2 filter_offsets[N_FILTER];
#endif

layout(location = 0) out vec4 o_out;

#define LIGHT_TYPE 0
#ifndef BIAS_MODE
#define BIAS_MODE 0
#endif
#ifndef WEIGHTS
#define WEIGHTS 0
#endif

float light_depth(vec3 q) {
    return dot(q - light_pos, light_axis);
}

#if BIAS_MODE != 0
//#include "bias_modes.glsl"
#endif

float to_w(float z) {
    float ndc = 2.0 * z - 1.0;
    return 2.0 * far * near / ((far + near) - ndc * (far - near));
}

// stored depth w' of the texel that `q` projects to; +inf outside the map (no caster)
float stored_w(vec3 q, ivec2 dt) {
    vec4 clip = light_vp * vec4(q, 1.0);
    if (clip.w <= 0.0) return 1.0 / 0.0;
    vec2 uv = clip.xy / clip.w * 0.5 + 0.5;
    ivec2 texel = ivec2(floor(uv * resolution)) + dt;
    int R = int(resolution);
    if (any(lessThan(texel, ivec2(0))) || any(greaterThanEqual(texel, ivec2(R)))) return 1.0 / 0.0;
    return to_w(texelFetch(depth_nearest, texel, 0).r);
}

// The depth the texel of `q` (offset by dt texels) is compared with: w, or
// with BIAS_MODE the receiver plane's depth at that texel's centre.
float texel_reference(vec3 q, ivec2 dt, float w) {
#if BIAS_MODE != 0
    vec4 clip = light_vp * vec4(q, 1.0);
    if (clip.w <= 0.0) return w;
    vec2 uv = clip.xy / clip.w * 0.5 + 0.5;
    vec2 c = (floor(uv * resolution) + vec2(dt) + 0.5) / resolution;
    float r = tap_reference(c, w);
    return (r > 0.0 && !isinf(r) && !isnan(r)) ? r : w;
#else
    return w;
#endif
}

// MODE 0: the depth a tap is compared with: where the map's ray through the tap
// point q meets the receiver's tangent plane (p, n) with receiver_plane
// (Isidoro 2006's receiver-plane depth, so that a receiver tilted to the light
// does not find itself in the wide blocker search), else the receiver's w.
float tap_depth(vec3 q, vec3 p, vec3 n, float w) {
#if BIAS_MODE != 0
    return texel_reference(q, ivec2(0), w);
#else
    if (!receiver_plane) return w;
    vec3 r = q - light_pos;
    float den = dot(n, r);
    if (abs(den) < tap_ray_min_cos * length(r)) return w;
    float lam = dot(n, p - light_pos) / den;
    return lam > 0.0 ? lam * dot(r, light_axis) : w;
#endif
}

void main() {
    vec3 n = normalize(v_normal);
    vec3 tl = light_pos - v_pos;
    vec3 l = normalize(tl);
    float cosn = dot(n, l);
    float sin_theta = sqrt(max(0.0, 1.0 - cosn * cosn));
    float w0 = dot(v_pos - light_pos, light_axis);
    vec3 p = v_pos + n * (normal_offset * 2.0 * max(w0, 0.0) * tan_half / resolution * sin_theta);
    float w = dot(p - light_pos, light_axis);
#if BIAS_MODE != 0
    // the receiver's plane, from derivatives taken here in uniform control flow (before the alpha test's discard)
    bias_setup(p, n, l, dFdx(p), dFdy(p));
#endif
    vec2 st = vec2(v_uv.x, 1.0 - v_uv.y);
    if (use_opacity_tex && texture(opacity_tex, st).r < alpha_threshold) discard;
#if MODE == 2
    o_out = vec4(0.0);
#elif MODE == 1
    float lit = 0.0;
    for (int i = 0; i < PCF_K; ++i)
        for (int j = 0; j < PCF_K; ++j)
        {
            ivec2 dt = ivec2(i - PCF_K / 2, j - PCF_K / 2);
            lit += (texel_reference(p, dt, w) - stored_w(p, dt) <= bias) ? 1.0 : 0.0;
        }
    float V = w > 0.0 ? lit / float(PCF_K * PCF_K) : 0.0;
  #if WEIGHTS == 1
    // the geometry term of this point of the light toward the receiver (V*'s weight)
    vec3 dl = v_pos - light_pos;
    float d2 = dot(dl, dl);
    float G = max(dot(light_axis, dl), 0.0) * max(-dot(n, dl), 0.0) / (d2 * d2);
    o_out = vec4(weight * G * V, weight * G, weight * V, 0.0);
  #else
    o_out = vec4(weight * V, 0.0, weight * V, 0.0);
  #endif
#else
    float V = 1.0;
    float w_b = -1.0;
    float found = 0.0;
    if (w > near) {
        // (1) blocker search on the plane w = near
        float t = (w - near) / w;
        float sum = 0.0;
        for (int k = 0; k < N_BLOCKER; ++k) {
            vec3 s = light_centre + blocker_offsets[k].x * light_x + blocker_offsets[k].y * light_y;
            vec3 q = p + t * (s - p);
            float ws = stored_w(q, ivec2(0));
            if (ws < tap_depth(q, p, n, w) - bias) {
                sum += ws;
                found += 1.0;
            }
        }
        if (found > 0.0) {
            // (2) the kernel at the mean blocker depth, (3) PCF over it
            w_b = sum / found;
            float tb = (w - w_b) / w;
            float lit = 0.0;
            for (int k = 0; k < N_FILTER; ++k) {
                vec3 s = light_centre + filter_offsets[k].x * light_x + filter_offsets[k].y * light_y;
                vec3 q = p + tb * (s - p);
                lit += (tap_depth(q, p, n, w) - stored_w(q, ivec2(0)) <= bias) ? 1.0 : 0.0;
            }
            V = lit / float(N_FILTER);
        }
    } else if (w <= 0.0) {
        V = 0.0;  // behind the light's plane: the one-sided emitter does not reach it
    }
    o_out = vec4(V, w, w_b, found);
#endif
}
