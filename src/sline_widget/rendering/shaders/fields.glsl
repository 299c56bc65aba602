// The view-dependent fields of docs/algorithms.md §2–3 at a vertex, from the per-vertex curvature of SurfaceFields.
// l points from the surface to the eye (DeCarlo's and rtsc's view vector; Sline's v = −l), so D_wκ is taken
// toward the camera as condition 2 of the suggestive contours needs (docs/algorithms.md §7).

uniform vec3 eye_model;   // the camera position in model space
uniform vec3 toward_eye;  // orthographic: the constant l
uniform bool orthographic;

vec3 to_eye(vec3 p) {
    return orthographic ? toward_eye : normalize(eye_model - p);
}

struct ViewFields {
    float ndotl;  // cos θ
    float kr_s;   // κ_r · sin²θ
    float dwkr;   // D_wκ, |w| = sin θ
    vec3 k;       // light gradient S·w, tangent
};

ViewFields view_fields(vec3 p, vec3 n, vec2 k12, vec3 e1, vec4 C) {
    vec3 l = to_eye(p);
    vec3 e2 = cross(n, e1);
    float c = dot(n, l);
    float x = dot(l, e1);
    float y = dot(l, e2);
    float s2 = x * x + y * y;
    ViewFields f;
    f.ndotl = c;
    f.kr_s = k12.x * x * x + k12.y * y * y;
    // head-on (w → 0) the radial direction is undefined: no crossing can be found there anyway
    float tau = s2 > 1e-12 ? (k12.y - k12.x) * x * y / s2 : 0.0;
    f.dwkr = s2 > 1e-12 ? (x * x * (C.x * x + 3.0 * C.y * y) + y * y * (3.0 * C.z * x + C.w * y)) / s2
                          - 2.0 * c * tau * tau
                        : 0.0;
    f.k = k12.x * x * e1 + k12.y * y * e2;
    return f;
}
