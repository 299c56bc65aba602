// Two-sided Phong under a headlight with Sline's Phong opacity O_pm (Eqs. 11–12, docs/algorithms.md §6.5), and the
// black-on-Phong compositing of hatching ink over it: shared by the forward fill (surface.glsl) and the
// deferred one (seeds.glsl writes the shading, deferred_fill.glsl adds the ink). With VERTEX_COLOR the colour is
// the structure's per-vertex one (v_color, interpolated) instead of its single `color`.

uniform vec3 color;
#if defined VERTEX_COLOR
in vec3 v_color;
#define BASE_COLOR v_color
#else
#define BASE_COLOR color
#endif
uniform float fade;  // Γ > 4: O_pm = (1 − fade)·O_p + fade
uniform float T_P;        // Eq. 11's (Stages.T_P_eq11: 1 above Γ = 4, where Eq. 12 weights O_p)
uniform float theta_c_p;
uniform float solid;  // Stages.solid · opacity: O_pm pulled toward 1, so an opaque focus hides what is behind

uniform float feature_size;
uniform bool orthographic_view;
uniform vec4 light;  // ambient, diffuse, specular, shininess
const float HALF_PI = 1.5707963267948966;

// (Phong colour, O_pm) at eye-space position p with eye-space normal n; kl = <k, l> (κ_w sin²θ), used when
// `curved` (below Γ = 5)
vec4 shade(vec3 p, vec3 n, bool front_facing, float kl, bool curved) {
    n = normalize(n);
    vec3 v = orthographic_view ? vec3(0.0, 0.0, 1.0) : normalize(-p);
    // open surfaces show their inside: light the side that faces the eye
    if (!front_facing) n = -n;
    float ndotl = max(dot(n, v), 0.0);
    float o_p = 0.0;
    if (curved && theta_c_p < HALF_PI - 1e-4) {
        float w_a = clamp((acos(ndotl) - theta_c_p) / (HALF_PI - theta_c_p), 0.0, 1.0);
        // Eq. 11 read with +T_P (docs/algorithms.md §7); <k,l> = −<k,v> is made dimensionless by F and saturated,
        // since F·κ reaches 50 on small folds and would switch Phong on at once as T_P leaves 0
        float w_k = (1.0 - exp(-max(kl * feature_size, 0.0))) * (1.0 - T_P) + T_P;
        // [choice] times T_P (√(Γ − 3) here, stages.py; 1 above Γ = 4): as T_P leaves 0, Eq. 6's rescaled
        // window makes grazing faces (sulcal walls seen edge-on) jump to near full opacity at once, the
        // largest step of the Γ sweep (0.52 of 255 at Γ 3 → 3.02 on the cortex, then 0.09)
        o_p = clamp(T_P * w_a * w_k, 0.0, 1.0);
    }
    float specular = pow(max(dot(reflect(-v, n), v), 0.0), light.w);
    vec3 c = min(BASE_COLOR * (light.x + light.y * ndotl) + light.z * specular, vec3(1.0));
    return vec4(c, mix((1.0 - fade) * o_p + fade, 1.0, solid));
}

// premultiplied RGBA of ink over the shading: ink covers what shading leaves and darkens the rest
vec4 ink_over(vec4 shaded, float ink, vec3 ink_color) {
    float o_pm = shaded.a;
    float alpha = o_pm + ink * (1.0 - o_pm);
    vec3 premultiplied = o_pm * (1.0 - ink) * shaded.rgb + (alpha - o_pm * (1.0 - ink)) * ink_color;
    return vec4(premultiplied, alpha);
}
