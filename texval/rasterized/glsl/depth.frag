#version 430
// Depth pass. Spot and directional maps keep the rasterized depth (slope bias
// through glPolygonOffset). A point light's cube map stores the Euclidean
// distance divided by `far`, with the polygon-offset slope term added here
// because writing gl_FragDepth bypasses glPolygonOffset.
in vec3 v_pos;
#if LIGHT_TYPE == 2
uniform vec3 light_pos;
uniform float far;
uniform float slope_bias;
#endif
void main() {
#if LIGHT_TYPE == 2
    float d = length(v_pos - light_pos) / far;
    float m = max(abs(dFdx(d)), abs(dFdy(d)));
    gl_FragDepth = clamp(d + slope_bias * m, 0.0, 1.0);
#endif
}
