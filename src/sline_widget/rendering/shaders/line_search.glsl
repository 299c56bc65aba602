// Line search (paper §3.4.3, Algorithm 1 in both directions; docs/algorithms.md §6.3): from each pixel,
// follow the screen-space light gradient forward and back until a seed's core or halo is hit; where the walk
// crosses that seed and how far it went give the ink, lightened by the contact regions passed through.
// Output: R hatch ink O_h·(1 − R), G the eye distance of the layer it was found on (for the fill's check).
// [choice] in place of Eq. 5's blend of the two directions' stroke values, each seed found draws a stroke
// (issue 17, for the paper's "characteristic strokes" of Fig. 6b): a dark core `stroke_width` pixels across with
// box-filtered edges and a shoulder beside it as dark as the halo's value, measured by the walk's own sub-pixel
// distance across the flow from the seed's centre line (seeds.glsl), not by the seed's texel regions; the core
// narrows to a tip where the stroke ends, at the search's reach or where it runs into a seed off its own line.
// The ink is the darkest stroke through the pixel, so one stroke may end in the start of another (§3.4).

#if defined VERTEX_SHADER
#include "fullscreen.glsl"
#endif

#if defined FRAGMENT_SHADER
uniform sampler2D prep;
uniform sampler2D flow;
#if defined COARSE
uniform sampler2D coarse;     // the seeds of the grid of twice the cell size (seeds.glsl)
uniform float coarse_blend;   // how far the ink has faded to the coarse grid's
#endif
uniform int max_steps;        // i_max; 1 gives stippling (paper Fig. 10)
uniform int coarse_steps;     // i_max of the coarse grid (≥ max_steps)
uniform float step_length;    // λ, pixels
uniform float tau_w;
uniform float depth_jump;     // an occlusion edge: eye distance changes more than this in one step
uniform float stroke_width;   // the core across a stroke, pixels
uniform float halo;           // the halo's stroke value (0.6 in the paper): the darkness of the shoulder is 1 − halo
uniform float taper;          // the share of the reach over which a stroke narrows to its tip
out vec4 ink;

// one grid's search along a walk: u the walk's distance across the flow from the centre of the seed found, I
// the distance walked to it (pixels), tau the damping so far (Algorithm 1), hit whether a seed was found
struct Search { float u; float I; float tau; bool hit; bool done; float own; };

bool on_seed(vec4 p) { return p.g < 0.0; }  // its core or halo (seeds.glsl)

Search start(vec4 p0) {
    // S leaves out the seed covering the start pixel
    return Search(0.0, 0.0, 1.0, false, false, on_seed(p0) ? p0.b : -1.0);
}

// the walk at `pos`, `off` from the centre of texel q, stepping along `dir`, where k on screen is `k`
void visit(inout Search s, vec4 pq, vec2 k, vec2 off, vec2 dir, int i) {
    if (s.done) return;
    if (on_seed(pq) && pq.b != s.own) {
        // the texel holds the offsets of its centre; adding the walk's own offset from it keeps both continuous
        // from one start pixel to the next, so a stroke's edges and ends are smooth, not staircases of texels
        s.u = pq.r + dot(vec2(-k.y, k.x), off);
        s.I = float(i) * step_length - (pq.a + dot(k, off)) * sign(dot(k, dir));
        s.hit = true;
        s.done = true;
    } else {
        s.tau *= 1.0 - tau_w * (1.0 - pq.g);
    }
}

// how far a seed `I` pixels ahead, crossed `u` pixels off its centre line, lets a stroke coming from the
// other side keep its width: it narrows to a point at the seed, over two widths, where the walk crosses the
// seed off its core (its halo keeps strokes apart, §3.4.2), not where it runs into its core, as one stroke
// ending in the start of another (§3.4). (Tapered over the stroke's whole reach, strokes across a narrow fold
// thinned out toward its floor, where the seeds of the other side stop them.)
float room(float u, float I) {
    float block = smoothstep(0.5 * stroke_width, 0.5 * stroke_width + 1.0, abs(u));
    return 1.0 - block * (1.0 - smoothstep(0.0, 2.0 * stroke_width + 2.0, I));
}

// the darkness of a stroke of core half-width a at distance u across it: the share of the pixel the core
// covers (a box filter, so the edges are anti-aliased and a tip narrower than a pixel fades), and over what it
// leaves a shoulder falling smoothly from 1 − halo at the core's edge to 0 half a core width (a pixel at
// least) beyond
float profile(float u, float a) {
    float core = clamp(min(a, u + 0.5) - max(-a, u - 0.5), 0.0, 1.0);
    float shoulder = (1.0 - halo) * (1.0 - smoothstep(0.0, max(a, 1.0), abs(u) - a)) * min(2.0 * a, 1.0);
    return core + (1.0 - core) * shoulder;
}

// the core's half-width at a point `left` pixels before the end of the stroke's reach, with `room` left by
// the seeds in its way, on a grid whose strokes are drawn `grown` of their width: a stroke narrows over `taper`
// of its reach to its tip, as a pen lifts
float half_width(float left, float room, float reach, float grown) {
    return 0.5 * stroke_width * grown * room * smoothstep(0.0, max(taper * reach, 1.0), left);
}

// the ink of one grid: the darkest of the strokes through the pixel, the seed's own (if it lies in one) and
// those found in either direction, each ending at its reach or where a seed off its line stops it (the one
// the other direction found, or the pixel's own)
float strokes(Search a, Search b, vec4 p0, float reach, float grown) {
    float room_a = a.hit ? room(a.u, a.I) : 1.0;
    float room_b = b.hit ? room(b.u, b.I) : 1.0;
    // on a seed, strokes from either side stop at its centre: `a` walked against k, so its stroke goes on along k
    float own_a = 1.0, own_b = 1.0;
    float d = 0.0;
    if (on_seed(p0)) {
        d = profile(p0.r, half_width(reach, min(room_a, room_b), reach, grown));
        own_a = room(p0.r, max(-p0.a, 0.0));
        own_b = room(p0.r, max(p0.a, 0.0));
    }
    if (a.hit) d = max(d, a.tau * profile(a.u, half_width(reach - a.I, min(room_b, own_a), reach, grown)));
    if (b.hit) d = max(d, b.tau * profile(b.u, half_width(reach - b.I, min(room_a, own_b), reach, grown)));
    return d;
}

void main() {
    ivec2 size = textureSize(flow, 0);
    ivec2 x = ivec2(gl_FragCoord.xy);
    vec4 f0 = texelFetch(flow, x, 0);
    if (f0.a <= 0.0 || f0.b <= 0.0) { ink = vec4(0.0, f0.a, 0.0, 1.0); return; }  // off the mesh, or no hatching
    vec4 p0 = texelFetch(prep, x, 0);
    Search fine[2];
#if defined COARSE
    vec4 c0 = texelFetch(coarse, x, 0);
    Search wide[2];
    int steps = coarse_steps;
#else
    int steps = max_steps;
#endif
    // [choice] Eq. 6's O_h falls to 0 on the floor of a fold that faces the viewer (w_a → 0 as θ → 0, and k
    // with it), so the strokes across a narrow fold broke in a white seam along its floor. Each walk notes the
    // highest O_h ahead of the pixel, falling off over the second half of the reach, up to where O_h is 0 (a ridge between
    // folds is not bridged, so no hatching spreads over it); where both directions see hatching on either side,
    // the strokes take the lower of the two there instead of the pixel's own
    float seen[2];
    int closing = max(max_steps, 1);
    for (int s = 0; s < 2; ++s) {
        seen[s] = 0.0;
        bool open = true;
        fine[s] = start(p0);
#if defined COARSE
        wide[s] = start(c0);
#endif
        vec2 prev = f0.xy * (s == 0 ? -1.0 : 1.0);
        vec2 pos = vec2(x) + 0.5;
        float depth = f0.a;
        vec2 dir = f0.xy;  // k at the walk's current pixel: the flow texel the last step read
        for (int i = 1; i <= steps; ++i) {
            if (dot(dir, prev) < 0.0) dir = -dir;  // k flips across κ_w = 0: keep going the same way
            if (dot(dir, dir) == 0.0) dir = prev;
            pos += step_length * dir;
            prev = dir;
            ivec2 q = ivec2(floor(pos));
            if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, size))) break;
            vec4 fq = texelFetch(flow, q, 0);
            if (fq.a <= 0.0 || abs(fq.a - depth) > depth_jump) break;  // off the mesh or over a contour
            depth = fq.a;
            // the walk steers by k interpolated between texels (with the texel's own k, walks from neighbouring
            // pixels part where they enter different texels), but not where k turns over between them, on the
            // floor of a fold: there the mean turns along the floor and the walk would follow it
            vec2 k = textureLod(flow, pos / vec2(size), 0.0).xy;
            dir = dot(k, k) > 0.25 ? normalize(k) : fq.xy;
            open = open && fq.b > 0.0;
            if (open) seen[s] = max(seen[s], fq.b * (1.0 - smoothstep(0.75, 1.0, float(i) / float(closing))));
            vec2 off = pos - (vec2(q) + 0.5);
            if (i <= max_steps) visit(fine[s], texelFetch(prep, q, 0), fq.xy, off, prev, i);
#if defined COARSE
            visit(wide[s], texelFetch(coarse, q, 0), fq.xy, off, prev, i);
            if (fine[s].done && wide[s].done && (i >= closing || !open)) break;
#else
            if (fine[s].done && (i >= closing || !open)) break;
#endif
        }
    }
#if defined COARSE
    // [choice] the grids cross-fade in darkness and in width: the fading grid's strokes thin out over the last
    // half of the fade (its ghosts, a grey copy of the pattern, read as halo stripes), the other's grow over
    // the first. In width alone (the darker of the two) both patterns were drawn at full darkness through the
    // middle of the fade and the cortex's orbit flicker (benchmarks/flicker.py) rose from 1.7 to 2.5
    float d = mix(strokes(fine[0], fine[1], p0, float(max_steps), min(2.0 - 2.0 * coarse_blend, 1.0)),
                  strokes(wide[0], wide[1], c0, float(steps), min(2.0 * coarse_blend, 1.0)), coarse_blend);
#else
    float d = strokes(fine[0], fine[1], p0, float(max_steps), 1.0);
#endif
    ink = vec4(max(f0.b, min(seen[0], seen[1])) * d, f0.a, 0.0, 1.0);
}
#endif
