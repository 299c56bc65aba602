// The filled surface: two-sided Phong under a headlight with Sline's Phong opacity O_pm (Eqs. 11–12,
// docs/algorithms.md §6.5) and the hatching ink, premultiplied by alpha. With OWN_DEPTH it writes the eye distance
// instead (a structure's own-depth and footprint texture). With OWN_TEST it draws only the structure's own
// nearest layer; with PEEL as well one layer of depth peeling: only what lies behind the previous layer and in
// front of the opaque surfaces and lines. With VERTEX_COLOR it shades with the per-vertex colour (in_color).
// With OCCLUDER it writes the eye distance and the structure's occlusion (passes/occlusion.py); with OCCLUSION
// what the occluders hide fades toward the page (occlusion.glsl).

#if defined VERTEX_SHADER
#if defined CURVATURE
#include "fields.glsl"
in vec3 in_field_normal;  // the (optionally smoothed) normal the curvature belongs to
in vec2 in_curvature;
in vec3 in_e1;
in vec4 in_dcurv;
out float v_kl;  // <k, l> = κ_w sin²θ: positive where radially convex
#endif
uniform mat4 view;
uniform mat4 projection;
uniform bool orthographic_view;
// eye units the fill is set back by along the view ray (plan.TIE_STEP): coincident surfaces of several structures
// keep the scene's order; v_position, which the own-layer tests read, stays where it is
uniform float tie_depth;
in vec3 in_position;
in vec3 in_normal;
out vec3 v_position;  // eye space
out vec3 v_normal;    // eye space
#if defined VERTEX_COLOR
in vec3 in_color;
out vec3 v_color;
#endif
void main() {
    vec4 p = view * vec4(in_position, 1.0);
    v_position = p.xyz;
    v_normal = mat3(view) * in_normal;
#if defined VERTEX_COLOR
    v_color = in_color;
#endif
#if defined CURVATURE
    ViewFields f = view_fields(in_position, in_field_normal, in_curvature, in_e1, in_dcurv);
    v_kl = dot(f.k, to_eye(in_position));
#endif
    vec3 q = p.xyz;
    if (orthographic_view) q.z -= tie_depth;
    else q *= (tie_depth - q.z) / -q.z;  // along the ray, to tie_depth farther in eye distance: exactly q at 0
    gl_Position = projection * vec4(q, 1.0);
}
#endif

#if defined FRAGMENT_SHADER
in vec3 v_position;
in vec3 v_normal;
#if defined OWN_DEPTH
out float frag;
void main() {
    frag = -v_position.z;
}
#elif defined OCCLUDER
uniform float occlusion;
out vec2 frag;
void main() {
    frag = vec2(-v_position.z, occlusion);
}
#else
#include "occlusion.glsl"
#if defined CURVATURE
in float v_kl;
#endif
#include "shading.glsl"
#if defined HATCH
uniform sampler2D ink_tex;  // R ink, G eye distance of the layer the preparation pass saw
uniform float ink_depth_tolerance;
#endif
#if defined OWN_TEST
// the structure's own nearest surface: eye distance in channel OWN_CHANNEL, 0 off its footprint
uniform float own_tolerance;
uniform ivec2 own_shift;
uniform ivec4 own_rect;
#include "placement.glsl"
#if defined MULTISAMPLE
uniform sampler2DMS own_depth;
#else
uniform sampler2D own_depth;
#endif
float own_at(int s) {
    ivec2 p = ivec2(gl_FragCoord.xy);
#if defined OWN_PLACED
    return in_rect(p, own_rect) ? texelFetch(own_depth, p + own_shift, s).OWN_CHANNEL : 0.0;
#else
    return texelFetch(own_depth, p, s).OWN_CHANNEL;
#endif
}
#endif
#if defined PEEL
#if defined MULTISAMPLE
uniform sampler2DMS opaque_depth;
uniform sampler2DMS previous_depth;
#define DEPTH_AT(t) texelFetch(t, ivec2(gl_FragCoord.xy), gl_SampleID)
#else
uniform sampler2D opaque_depth;
uniform sampler2D previous_depth;
#define DEPTH_AT(t) texelFetch(t, ivec2(gl_FragCoord.xy), 0)
#endif
uniform bool first_layer;
#include "unpeeled.glsl"
#endif
uniform int layer_mode;  // 0 the frame, 1 shading only, 2 hatching only
uniform vec3 line_color;
uniform float opacity;
out vec4 frag;
void main() {
#if defined PEEL
    // the same program draws every layer, so a surface already peeled has the same depth and goes (up to the
    // rounding of the depth buffer it was stored in, unpeeled.glsl)
    if (gl_FragCoord.z >= DEPTH_AT(opaque_depth).r) discard;
    if (!first_layer && gl_FragCoord.z <= DEPTH_AT(previous_depth).r + PEELED) discard;
    // only its own nearest layer, per sample
#if defined MULTISAMPLE
    if (-v_position.z > own_at(gl_SampleID) + own_tolerance) discard;
#else
    if (-v_position.z > own_at(0) + own_tolerance) discard;
#endif
    mark_unpeeled();
#elif defined OWN_TEST
    // only its own nearest layer; with multisampling the farthest of the pixel's samples decides, so a
    // pixel on the edge of a fold keeps both layers and the depth test sorts its samples
    float own = 0.0;
#if defined MULTISAMPLE
    for (int i = 0; i < textureSamples(own_depth); ++i) own = max(own, own_at(i));
#else
    own = own_at(0);
#endif
    if (-v_position.z > own + own_tolerance) discard;
#endif
#if defined CURVATURE
    vec4 shaded = shade(v_position, v_normal, gl_FrontFacing, v_kl, true);
#else
    vec4 shaded = shade(v_position, v_normal, gl_FrontFacing, 0.0, false);
#endif
    float ink = 0.0;
#if defined HATCH
    // the hatching of this structure's nearest layer (its preparation pass saw only that one)
    vec2 ink_at = texelFetch(ink_tex, ivec2(gl_FragCoord.xy), 0).rg;
    if (abs(ink_at.g + v_position.z) < ink_depth_tolerance) ink = ink_at.r;
#endif
    if (layer_mode == 1) ink = 0.0;        // the shading layer alone
    if (layer_mode == 2) shaded.a = 0.0;   // the hatching layer alone
#if defined PEEL && defined MULTISAMPLE
    float kept = unoccluded_sample(ivec2(gl_FragCoord.xy), -v_position.z);
#else
    float kept = unoccluded(ivec2(gl_FragCoord.xy), -v_position.z, fwidth(v_position.z));
#endif
    frag = ink_over(shaded, ink, line_color) * (opacity * kept);
}
#endif
#endif
