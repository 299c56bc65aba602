// fields.glsl per vertex, captured by transform feedback: the GLSL side of the test against the numpy reference.

#if defined VERTEX_SHADER
#include "fields.glsl"
#include "field_inputs.glsl"
out float out_ndotl;
out float out_kr_s;
out float out_dwkr;
out vec3 out_k;
void main() {
    ViewFields f = view_fields(in_position, in_field_normal, in_curvature, in_e1, in_dcurv);
    out_ndotl = f.ndotl;
    out_kr_s = f.kr_s;
    out_dwkr = f.dwkr;
    out_k = f.k;
}
#endif
