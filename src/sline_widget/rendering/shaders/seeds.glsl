// Smart seeds (paper §3.4.1–3.4.2, Eqs. 2–4, 6; docs/algorithms.md §6.1–6.2, 6.4): the preparation textures of one
// structure's line-search hatching. Each fragment is projected along its normal onto a face of a model-space
// grid (polycube style, so no texture coordinates are needed), classified against the seed of that cell face
// as core, halo, contact or outside, and trimmed across the projected light gradient k'.
//   prep: on the seed (its core and halo) R and A the signed distances in pixels across and along the flow from
//     its centre, and G = −1; elsewhere G the permeability ρ (1 outside or trimmed). B seed id
//   flow: RG screen-space direction of k (unit, pixels), B hatch opacity O_h, A eye distance (0 off the mesh)
//   coarse: prep on the grid of twice the cell size, written while the camera distance nears the next
//     power-of-two level (with FADE), so the line search fades the seeds from one grid to the next
//     instead of switching (the paper's proposal against popping, §3.4.5)
// With DEFERRED it shades the same nearest layer as well (deferred_fill.glsl adds the ink), so a single-sampled
// frame rasterises the mesh once for hatching and fill together:
//   shading: RGB Phong colour, A Phong opacity O_pm
// (with VERTEX_COLOR as well, shaded with the per-vertex colour in_color)

#if defined VERTEX_SHADER
#include "fields.glsl"
uniform mat4 view;
uniform mat4 projection;
#include "field_inputs.glsl"
out vec3 v_model;
out vec3 v_normal;
out vec3 v_k;
out float v_eye_depth;
#if defined DEFERRED
in vec3 in_normal;
out vec3 v_position;  // eye space
out vec3 v_shading_normal;  // the mesh's own normal, eye space, as the forward fill shades with
out float v_kl;
#if defined VERTEX_COLOR
in vec3 in_color;
out vec3 v_color;
#endif
#endif
void main() {
    ViewFields f = view_fields(in_position, in_field_normal, in_curvature, in_e1, in_dcurv);
    v_model = in_position;
    v_normal = in_field_normal;
    v_k = f.k;
    vec4 e = view * vec4(in_position, 1.0);
    v_eye_depth = -e.z;
#if defined DEFERRED
    v_position = e.xyz;
    v_shading_normal = mat3(view) * in_normal;
    v_kl = dot(f.k, to_eye(in_position));
#if defined VERTEX_COLOR
    v_color = in_color;
#endif
#endif
    gl_Position = projection * e;
}
#endif

#if defined FRAGMENT_SHADER
#include "fields.glsl"
uniform mat4 view_projection;
uniform vec2 viewport;        // the tile's size in pixels
uniform vec3 bounds_lo;       // the mesh's box corner: the grids start half a cell below it
uniform float cell;           // cs, model units
uniform float beta;           // contact-region factor (1.8 in the paper)
uniform float theta_c_h;      // Eq. 10
uniform float stroke_width;   // the stroke's core in pixels (line_search.glsl): the seed is made wide enough for it
#include "shading.glsl"
in vec3 v_model;
in vec3 v_normal;
in vec3 v_k;
in float v_eye_depth;
layout(location = 0) out vec4 prep;
layout(location = 1) out vec4 flow;
#if defined FADE
layout(location = 2) out vec4 coarse;
#endif
#if defined DEFERRED
in vec3 v_position;
in vec3 v_shading_normal;
in float v_kl;
#if defined FADE
layout(location = 3) out vec4 shading;
#else
layout(location = 2) out vec4 shading;
#endif
#endif

uint hash(uvec4 v) {
    uint h = v.x * 0x8da6b343u ^ v.y * 0xd8163841u ^ v.z * 0xcb1ab31fu ^ v.w * 0x165667b1u;
    h ^= h >> 16; h *= 0x7feb352du; h ^= h >> 15; h *= 0x846ca68bu; h ^= h >> 16;
    return h;
}

// pixels on screen per model unit of the tangent vector t at p, and the screen direction of k (unit) there
vec2 screen_of(vec3 p, vec3 t) {
    vec4 h = view_projection * vec4(p, 1.0);
    vec4 dh = view_projection * vec4(t, 0.0);
    return (dh.xy * h.w - h.xy * dh.w) / (h.w * h.w) * 0.5 * viewport;
}

// the seed of the cell face that point p (normal n, the face's cos θ = ndotl) projects onto, on the grid of
// cell size `cs`, with k on screen along the unit `flow_dir`: (offset across in pixels, permeability or −1 on
// the seed, seed id, offset along in pixels)
vec4 seed_at(vec3 p, vec3 n, float ndotl, float cs, vec2 flow_dir) {
    vec3 grid_origin = bounds_lo - 0.5 * cs;
    // the cell face whose normal is closest to n: the dominant axis and its sign
    vec3 an = abs(n);
    int axis = an.x >= an.y && an.x >= an.z ? 0 : (an.y >= an.z ? 1 : 2);
    float sigma = n[axis] >= 0.0 ? 1.0 : -1.0;
    vec3 face = vec3(0.0);
    face[axis] = sigma;
    vec3 g = floor((p - grid_origin) / cs);
    float plane = grid_origin[axis] + cs * (g[axis] + (sigma > 0.0 ? 1.0 : 0.0));
    vec3 pp = p + ((plane - p[axis]) / n[axis]) * n;  // projected along the normal (Fig. 3)
    vec3 cg = floor((pp - grid_origin) / cs);
    vec3 centre = grid_origin + cs * (cg + 0.5);
    centre[axis] = plane;
    cg[axis] = g[axis];

    vec3 kt = v_k - dot(v_k, face) * face;
    float kl = length(kt);
    vec3 kp = kl > 0.0 ? kt / kl : vec3(0.0);
    float sr = 0.25 * cs * (2.0 - ndotl);  // Eq. 3: larger seeds on faces that turn away
    vec3 offset = pp - centre;
    // [choice] the stroke's cross-section is measured in pixels, not in seed regions (issue 17): a region
    // boundary is a staircase of texels and a halo ring a grey band, where a pen stroke has a dark core of
    // one width and anti-aliased edges. Across the flow lies b, in the face plane; the surface moves by
    // t = b − ⟨b,n⟩n where its projection onto the plane moves by b, and on screen by J·t, of which only the
    // part across the screen flow separates strokes.
    vec3 b = cross(face, kp);
    vec3 t = b - dot(b, n) * n;
    vec3 along = kp - dot(kp, n) * n;
    float across_px = dot(vec2(-flow_dir.y, flow_dir.x), screen_of(p, t));  // signed, pixels per model unit
    float along_px = length(screen_of(p, along));
    float lateral = dot(offset, b);
    // the seed reaches across the whole stroke and its shoulder (never past its cell), and along the flow
    // over three pixels at least: a search stepping one pixel at a time stepped over thinner ones, or not,
    // by the sub-pixel phase of its walk, and strokes broke up into dots
    float reach = abs(across_px) > 0.0 ? (stroke_width + 2.0) / abs(across_px) : 0.0;
    float sr_hit = clamp(reach, sr, 0.5 * cs);
    float band = max(0.25 * sr, along_px > 0.0 ? 1.5 / along_px : 0.0);
    bool valid = abs(dot(kp, offset)) < band;  // Eq. 2: d1, d2 of opposite sign

    float u = 0.0, v = 0.0, permeability = 1.0;
    if (valid && kl > 0.0) {
        float r = length(offset);
        if (r < sr_hit) {  // core and halo: ρ = 0, marked −1 (the line search shapes the strokes)
            u = lateral * across_px;
            v = dot(offset, kp) * dot(flow_dir, screen_of(p, along));
            permeability = -1.0;
        } else if (r < beta * sr_hit) {
            permeability = (r - sr_hit) / ((beta - 1.0) * sr_hit);  // Eq. 4
        }
    }
    uint id = hash(uvec4(ivec4(cg, axis * 2 + (sigma > 0.0 ? 1 : 0)) + ivec4(1 << 20))) & 0xFFFFFFu;
    return vec4(u, permeability, float(id) / 16777216.0, v);
}

void main() {
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;
    vec3 p = v_model;
    vec3 l = to_eye(p);
    float ndotl = clamp(dot(n, l), 0.0, 1.0);
    // k on screen: the derivative of the projected point along k (docs/algorithms.md §6.2)
    vec2 d = screen_of(p, v_k);
    float dl = length(d);
    vec2 flow_dir = dl > 0.0 ? d / dl : vec2(0.0);
    prep = seed_at(p, n, ndotl, cell, flow_dir);
#if defined FADE
    coarse = seed_at(p, n, ndotl, 2.0 * cell, flow_dir);
#endif

    // Eq. 6 with Eq. 10's angular window; w_k = <k, v> = −<k, l>
    float o_h = 0.0;
    if (theta_c_h < HALF_PI - 1e-4) {
        float w_a = clamp((acos(ndotl) - theta_c_h) / (HALF_PI - theta_c_h), 0.0, 1.0);
        // clamped to 1 as well as below (docs/algorithms.md §6.4); the hatched area still grows from the contours
        // continuously as θ_c falls, which is what keeps the transition seamless
        o_h = clamp(-dot(v_k, l) * feature_size * w_a, 0.0, 1.0);
    }
    flow = vec4(flow_dir, o_h, v_eye_depth);
#if defined DEFERRED
    shading = shade(v_position, v_shading_normal, gl_FrontFacing, v_kl, true);
#endif
}
#endif
