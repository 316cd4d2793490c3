// Cascaded shadow maps for a directional light (
// texval.rasterized.cascades documents the choices). CASCADES (a define) is
// the number N of cascades; all N depth maps are tiles of one atlas texture
// (depth_nearest), cascade k at texel offset cascade_tile[k], each R x R.
// Pasted into light.frag after its uniforms. Every number is a uniform.
#define MAX_CASCADES 8
uniform mat4 cascade_vp[MAX_CASCADES];        // camera-relative world -> clip, per cascade
uniform float cascade_split[MAX_CASCADES + 1]; // view depths d_0 .. d_N (metres along view_forward)
uniform float cascade_near[MAX_CASCADES];      // each map's depth range (light-space depth w)
uniform float cascade_far[MAX_CASCADES];
uniform float cascade_window[MAX_CASCADES];    // each map's world width (metres)
uniform float cascade_bias_scale[MAX_CASCADES]; // bias of cascade k = bias * scale_k
uniform ivec2 cascade_tile[MAX_CASCADES];      // texel offset of cascade k in the atlas
uniform vec3 view_forward;                     // the camera's unit forward axis
uniform float cascade_blend;                   // share W of each cascade cross-faded into the next

// The cascade whose view-depth range holds the camera-relative point q.
int cascade_of(vec3 q) {
    float vd = dot(q, view_forward);
    int k = 0;
    for (int i = 1; i < CASCADES; ++i) k += (vd >= cascade_split[i]) ? 1 : 0;
    return k;
}

float cascade_to_w(int k, float z) {
    return cascade_near[k] + z * (cascade_far[k] - cascade_near[k]);
}

// Per-tap values (w - w'_i) / scale_k of cascade k at receiver point q with
// depth w (lit when <= bias), V of the filter, and w' of the nearest texel.
void cascade_taps(int k, vec3 q, float w, out float t[NTAPS_C], out float V, out float w_near) {
    vec4 clip = cascade_vp[k] * vec4(q, 1.0);
    vec2 uv = clip.xy * 0.5 + 0.5;
    int R = int(resolution);
    ivec2 texel = ivec2(floor(uv * resolution));
    bool inside = all(greaterThanEqual(texel, ivec2(0))) && all(lessThan(texel, ivec2(R)));
    ivec2 o = cascade_tile[k];
    float s = cascade_bias_scale[k];
    w_near = inside ? cascade_to_w(k, texelFetch(depth_nearest, o + texel, 0).r) : 1.0 / 0.0;
#if FILTER == 0
    t[0] = (w - w_near) / s;
#elif FILTER == 1
    for (int i = 0; i < PCF_K; ++i)
        for (int j = 0; j < PCF_K; ++j) {
            ivec2 tt = clamp(texel + ivec2(i - PCF_K / 2, j - PCF_K / 2), ivec2(0), ivec2(R - 1));
            t[i * PCF_K + j] = inside ? (w - cascade_to_w(k, texelFetch(depth_nearest, o + tt, 0).r)) / s : -1.0 / 0.0;
        }
#else
    t[0] = (w - w_near) / s;
#endif
#if FILTER == 2
    // the 2 x 2 bilinear compare by hand, within the cascade's tile
    vec2 f = uv * resolution - 0.5;
    vec2 b = floor(f);
    vec2 fr = f - b;
    V = 0.0;
    for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j) {
            ivec2 tt = clamp(ivec2(b) + ivec2(i, j), ivec2(0), ivec2(R - 1));
            float lit = ((w - cascade_to_w(k, texelFetch(depth_nearest, o + tt, 0).r)) / s <= bias) ? 1.0 : 0.0;
            V += lit * (i == 1 ? fr.x : 1.0 - fr.x) * (j == 1 ? fr.y : 1.0 - fr.y);
        }
    V = inside ? V : 1.0;
#else
    float lit_taps = 0.0;
    for (int i = 0; i < NTAPS_C; ++i) lit_taps += (t[i] <= bias) ? 1.0 : 0.0;
    V = lit_taps / float(NTAPS_C);
#endif
}
