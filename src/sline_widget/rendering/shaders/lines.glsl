// Object-space contours, silhouettes and suggestive contours (paper §3.2–3.3, Eqs. 1, 8, 9; docs/algorithms.md §2,
// §4, §5). The geometry shader finds the zero crossings of <n,l> and of κ_r·sin²θ in each triangle and emits
// a quad p̂ → p̂ + a·n̂ sticking out of the surface, a = width · T with the width in screen units (pixels at
// p̂'s depth). The fragment shader tells silhouette from contour by the structure's own footprint: outside it
// the quad is the outline against everything that is not itself.
// The contour of the smoothed normals can lie inside the footprint of a coarse or open mesh and leave the
// outline open, so the mesh's own outline is drawn too: each edge between a front- and a back-facing face
// (the faces' own normals) and each boundary edge, as a quad on the far side of the edge from its face,
// kept only off the footprint.
// A suggestive contour is drawn where the CPU found one on the face too, faded by the length of its chain on
// screen (passes/lines.py, geometry.suggestive_fade): short fragments are dust.

#if defined VERTEX_SHADER
#include "fields.glsl"
#include "field_inputs.glsl"
out vec3 vs_position;
out vec3 vs_normal;
out vec3 vs_fields;  // cos θ, κ_r sin²θ, D_wκ
void main() {
    ViewFields f = view_fields(in_position, in_field_normal, in_curvature, in_e1, in_dcurv);
    vs_position = in_position;
    vs_normal = in_field_normal;
    vs_fields = vec3(f.ndotl, f.kr_s, f.dwkr);
}
#endif

#if defined GEOMETRY_SHADER
#include "fields.glsl"
#if defined MULTISAMPLE
#define OWN_SAMPLER sampler2DMS
#else
#define OWN_SAMPLER sampler2D
#endif
// triangles with adjacency: the triangle is 0, 2, 4; 1, 3, 5 the far vertices of the faces across its edges
// (resources.py), or the triangle's own third vertex at a boundary edge
layout(triangles_adjacency) in;
layout(triangle_strip, max_vertices = 20) out;
in vec3 vs_position[];
in vec3 vs_normal[];
in vec3 vs_fields[];
uniform mat4 view;
uniform mat4 projection;
uniform mat4 view_projection;
uniform vec2 viewport;      // the tile's size in pixels
uniform float width_px;     // the line width in pixels (Eq. 8 without T, in screen units: stages.line_pixels)
uniform float T_contour;    // max(T_S, T_C): the contour quad's length in widths
uniform float T_SC;         // > 0: look for suggestive contours
uniform float t_d_F2;       // t_d / F²: condition 2
uniform float cos_theta_c;  // condition 3, acos(cos θ) > θ_c ⇔ cos θ < cos θ_c
out float g_across;         // distance from the surface across the quad, in line widths
out float g_eye_depth;
flat out int g_kind;        // 1 contour (silhouette or interior), 2 the mesh's outline, 3 suggestive
flat out float g_fade;      // how much of the line shows: a suggestive contour's fade, else 1
flat out vec2 g_out;        // the quad's direction away from the surface on screen (unit, pixels)

// per face of the draw (gl_PrimitiveIDIn), how much of its suggestive contour shows: 0 none, up to 1 as its
// chain grows long on screen (geometry.suggestive_fade, resources.py line_faces)
layout(std430, binding = 0) readonly buffer SuggestiveFade { float suggestive_fade[]; };

const int CONTOUR = 1;
const int OUTLINE = 2;
const int SUGGESTIVE = 3;

// the lone vertex whose sign differs from the other two (zero counts with the pair), or −1
int lone(vec3 f) {
    for (int i = 0; i < 3; ++i) {
        float a = f[i], b = f[(i + 1) % 3], c = f[(i + 2) % 3];
        if ((a < 0.0 && b >= 0.0 && c >= 0.0) || (a > 0.0 && b <= 0.0 && c <= 0.0)) return i;
    }
    return -1;
}

// the structure's own nearest surface (eye distance, 0 off its footprint), read by the fragment shader per
// sample; here at sample 0, to drop quads that lie behind it whole
uniform OWN_SAMPLER own_depth;
uniform ivec2 own_shift;
uniform ivec4 own_rect;
#include "placement.glsl"
uniform float hidden_margin;  // model units behind the own surface that no end of a quad can reach out of

struct Corner { vec4 clip; float eye_depth; };

// the line width at p in model units: width_px at p's depth (a length across the view ray there spans
// projection[1][1] · viewport.y / 2 / w pixels a unit, w the clip w: the eye depth, or 1 in an orthographic view)
float width_at(vec3 p) {
    float w = max((view_projection * vec4(p, 1.0)).w, 1e-30);
    return width_px * 2.0 * w / (projection[1][1] * viewport.y);
}

// `across` widths (`width` model units each) from p along n, moved half a width toward the eye along the view
// ray (the screen position stays) so the line wins over its own surface
Corner corner(vec3 p, vec3 n, float across, float width) {
    vec3 q = p + across * width * n;
    q += 0.5 * width * to_eye(q);
    vec4 e = view * vec4(q, 1.0);
    return Corner(projection * e, -e.z);
}

bool hidden(Corner c) {
    if (c.clip.w <= 0.0) return false;
    ivec2 p = ivec2(floor((c.clip.xy / c.clip.w * 0.5 + 0.5) * viewport));
    if (!in_rect(p, own_rect)) return false;
    float own = texelFetch(own_depth, p + own_shift, 0).OWN_CHANNEL;
    return own > 0.0 && c.eye_depth > own + hidden_margin;
}

vec2 g_out_of;
float g_fade_of;
void emit(Corner c, float across, int kind) {
    gl_Position = c.clip;
    g_out = g_out_of;
    g_fade = g_fade_of;
    g_across = across;
    g_eye_depth = c.eye_depth;
    g_kind = kind;
    EmitVertex();
}

// `extent` widths from p along n, but at least a pixel on screen: a thinner quad misses the pixel centres in
// places, so a line in a small or single-sampled frame would break into dashes (the fragment shader makes
// what is wider than the line as faint as the line is thin). At most MAX_REACH widths, where n points
// nearly at the eye and a pixel would be far out toward the camera.
const float MAX_REACH = 16.0;
float reach(vec3 p, vec3 n, float extent, float width) {
    vec4 a = view_projection * vec4(p, 1.0), b = view_projection * vec4(p + width * n, 1.0);
    float pixels = length((b.xy / b.w - a.xy / a.w) * 0.5 * viewport);
    return max(extent, min(1.0 / max(pixels, 1e-6), MAX_REACH));
}

// the quad from pa and pb along na and nb, `extent` widths long
void band(vec3 pa, vec3 pb, vec3 na, vec3 nb, float extent, int kind) {
    float wa = width_at(pa), wb = width_at(pb);
    float ra = reach(pa, na, extent, wa), rb = reach(pb, nb, extent, wb);
    Corner a0 = corner(pa, na, 0.0, wa), a1 = corner(pa, na, ra, wa);
    Corner b0 = corner(pb, nb, 0.0, wb), b1 = corner(pb, nb, rb, wb);
    // a contour behind the structure's own surface (the far side, the depths of a fold) would be discarded
    // fragment by fragment; dropped here, it costs llvmpipe no primitive
    if (hidden(a0) && hidden(a1) && hidden(b0) && hidden(b1)) return;
    vec2 out_a = a1.clip.xy / a1.clip.w - a0.clip.xy / a0.clip.w, out_b = b1.clip.xy / b1.clip.w - b0.clip.xy / b0.clip.w;
    vec2 out_dir = (out_a + out_b) * viewport;
    g_out_of = length(out_dir) > 0.0 ? normalize(out_dir) : vec2(0.0);
    emit(a0, 0.0, kind);
    emit(a1, ra, kind);
    emit(b0, 0.0, kind);
    emit(b1, rb, kind);
    EndPrimitive();
}

// the triangle's corner i (0, 1, 2) in the adjacency layout
vec3 P(int i) { return vs_position[2 * i]; }

// the quad between the crossings at t_j on edge (i, j) and t_k on edge (i, k), `extent` widths long
void quad(int i, int j, int k, float tj, float tk, float extent, int kind) {
    vec3 pa = mix(P(i), P(j), tj), pb = mix(P(i), P(k), tk);
    vec3 na = normalize(mix(vs_normal[2 * i], vs_normal[2 * j], tj));
    vec3 nb = normalize(mix(vs_normal[2 * i], vs_normal[2 * k], tk));
    band(pa, pb, na, nb, extent, kind);
}

bool faces_eye(vec3 a, vec3 b, vec3 c) {
    return dot(cross(b - a, c - a), to_eye(a)) > 0.0;
}

// edge (i, i+1) as the outline where it is one: a boundary edge, or an edge of this front face whose
// neighbour faces away; the quad runs across the view ray, away from the face's third corner
void outline_edge(int i, bool front) {
    int j = (i + 1) % 3, k = (i + 2) % 3;
    vec3 a = P(i), b = P(j), far = vs_position[2 * i + 1];
    bool boundary = far == P(k);
    if (!boundary && !(front && !faces_eye(b, a, far))) return;
    vec3 m = cross(b - a, to_eye(0.5 * (a + b)));
    if (dot(m, P(k) - a) > 0.0) m = -m;
    float len = length(m);
    if (len <= 0.0) return;
    m /= len;
    band(a, b, m, m, T_contour, OUTLINE);
}
void main() {
    vec3 c = vec3(vs_fields[0].x, vs_fields[2].x, vs_fields[4].x);
    vec3 kr = vec3(vs_fields[0].y, vs_fields[2].y, vs_fields[4].y);
    vec3 dw = vec3(vs_fields[0].z, vs_fields[2].z, vs_fields[4].z);

    g_fade_of = 1.0;
    if (T_contour > 0.0) {
        bool front = faces_eye(P(0), P(1), P(2));
        for (int e = 0; e < 3; ++e) outline_edge(e, front);
        int i = lone(c);
        if (i >= 0) {
            int j = (i + 1) % 3, k = (i + 2) % 3;
            quad(i, j, k, c[i] / (c[i] - c[j]), c[i] / (c[i] - c[k]), T_contour, CONTOUR);
        }
    }

    g_fade_of = T_SC > 0.0 ? suggestive_fade[gl_PrimitiveIDIn] : 0.0;
    if (g_fade_of > 0.0 && (c.x > 0.0 || c.y > 0.0 || c.z > 0.0)) {
        int i = lone(kr);
        if (i >= 0) {
            int j = (i + 1) % 3, k = (i + 2) % 3;
            float tj = kr[i] / (kr[i] - kr[j]), tk = kr[i] / (kr[i] - kr[k]);
            float ca = mix(c[i], c[j], tj), cb = mix(c[i], c[k], tk);
            float da = mix(dw[i], dw[j], tj), db = mix(dw[i], dw[k], tk);
            float sa = sqrt(max(1.0 - ca * ca, 0.0)), sb = sqrt(max(1.0 - cb * cb, 0.0));
            // condition 2 (D_ŵκ = D_wκ / sin θ > t_d) and condition 3 (θ > θ_c, front-facing) at both ends
            bool pass = da > t_d_F2 * sa && db > t_d_F2 * sb
                     && ca > 0.0 && cb > 0.0 && ca < cos_theta_c && cb < cos_theta_c;
            if (pass) quad(i, j, k, tj, tk, 1.0, SUGGESTIVE);
        }
    }
}
#endif

#if defined FRAGMENT_SHADER
// eye distance of the structure's own nearest surface (in channel OWN_CHANNEL), per sample; 0 off its footprint
#include "samples.glsl"
uniform SAMPLER own_depth;
uniform ivec2 own_shift;
uniform ivec4 own_rect;
#include "placement.glsl"
#if defined OWN_PLACED
#define OWN_DEPTH(p) (in_rect(p, own_rect) ? AT(own_depth, p + own_shift).OWN_CHANNEL : 0.0)
#else
#define OWN_DEPTH(p) AT(own_depth, p).OWN_CHANNEL
#endif
#if defined OPAQUE_TEST
// drawn into a line layer (passes/lines.py line_layer) with a depth buffer of its own: hidden by the opaque fills
uniform SAMPLER opaque_depth;
#endif
uniform vec3 line_color;
uniform float opacity;
uniform float T_S;
uniform float T_C;
uniform float T_SC;
uniform float depth_tolerance;
uniform int layer;  // 0 everything; 1 silhouette, 2 interior contours, 3 suggestive contours only
#include "occlusion.glsl"
in float g_across;
in float g_eye_depth;
flat in int g_kind;
flat in float g_fade;
flat in vec2 g_out;
out vec4 frag;
// how far (in line widths) an interior contour looks ahead for the edge of its footprint
const float HUG_WIDTHS = 6.0;
const int HUG_STEPS = 24;
void main() {
#if defined OPAQUE_TEST
    if (gl_FragCoord.z >= AT(opaque_depth, ivec2(gl_FragCoord.xy)).r) discard;
#endif
    float own = OWN_DEPTH(ivec2(gl_FragCoord.xy));
    bool covered = own > 0.0;
    if (covered && g_eye_depth > own + depth_tolerance) discard;  // behind its own surface
    // inside its own footprint a contour quad is an interior contour (width T_C), outside the outline (T_S);
    // the mesh's outline only closes the outline
    if (g_kind == 2 && covered) discard;
    int kind = g_kind == 3 ? 3 : covered ? 2 : 1;
    float allowed = kind == 1 ? T_S : kind == 2 ? T_C : T_SC;
    // a line thinner than a pixel is drawn one pixel wide and as faint as its width, so it fades in evenly
    // as T grows instead of breaking into the dots that multisampling would leave of it
    float per_pixel = max(fwidth(g_across), 1e-6);
    // a contour of the smoothed normals running just inside the footprint, along the mesh's own outline (a
    // coarse mesh, a thin flap), would double that outline: the footprint's edge lies ahead of it, past the
    // end of its quad (a quad that reaches the edge goes on as the outline and is kept)
    if (kind == 2 && g_kind == 1) {
        float to_end = (max(allowed, per_pixel) - g_across) / per_pixel;
        int steps = min(int(HUG_WIDTHS / per_pixel), HUG_STEPS);
        for (int i = 1; i <= steps; ++i) {
            if (OWN_DEPTH(ivec2(gl_FragCoord.xy + g_out * float(i))) <= 0.0) {
                if (float(i) > to_end + 1.5) discard;
                break;
            }
        }
    }
    if (allowed <= 0.0 || g_across > max(allowed, per_pixel)) discard;
    if (layer != 0 && layer != kind) discard;
#if defined MULTISAMPLE
    float kept = unoccluded_sample(ivec2(gl_FragCoord.xy), g_eye_depth);
#else
    float kept = unoccluded(ivec2(gl_FragCoord.xy), g_eye_depth, 0.0);
#endif
    float a = opacity * min(allowed / per_pixel, 1.0) * g_fade * kept;
    frag = vec4(line_color * a, a);
}
#endif
