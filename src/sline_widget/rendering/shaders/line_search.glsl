// Line search (paper §3.4.3, Algorithm 1 in both directions, Eq. 5; docs/algorithms.md §6.3): from each pixel,
// follow the screen-space light gradient forward and back until a seed's core or halo is hit; the stroke
// value there, lightened by the contact regions passed through, and the distances walked give the ink.
// Output: R hatch ink O_h·(1 − R), G the eye distance of the layer it was found on (for the fill's check).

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
out vec4 ink;

// one grid's search along a walk: R the stroke value found, I the steps to it, tau the damping so far
struct Search { float R; float I; float tau; bool done; float own; };

Search start(vec4 p0, float steps) {
    // S leaves out the seed covering the start pixel
    return Search(1.0, steps, 1.0, false, p0.a >= 2.0 ? p0.b : -1.0);
}

void visit(inout Search s, vec4 pq, int i) {
    if (s.done) return;
    if (pq.a >= 2.0 && pq.b != s.own) {
        s.R = s.tau * pq.r + (1.0 - s.tau);
        s.I = float(i);
        s.done = true;
    } else {
        s.tau *= 1.0 - tau_w * (1.0 - pq.g);
    }
}

// Eq. 5: the two directions' stroke values weighted by the other one's distance; the seed itself stays visible
float stroke(Search a, Search b, vec4 p0) {
    float r = (a.R * b.I + b.R * a.I) / (a.I + b.I);
    return p0.a >= 2.0 ? min(r, p0.r) : r;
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
    for (int s = 0; s < 2; ++s) {
        fine[s] = start(p0, float(max_steps));
#if defined COARSE
        wide[s] = start(c0, float(steps));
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
            dir = fq.xy;
            if (i <= max_steps) visit(fine[s], texelFetch(prep, q, 0), i);
#if defined COARSE
            visit(wide[s], texelFetch(coarse, q, 0), i);
            if (fine[s].done && wide[s].done) break;
#else
            if (fine[s].done) break;
#endif
        }
    }
    float r = stroke(fine[0], fine[1], p0);
#if defined COARSE
    r = mix(r, stroke(wide[0], wide[1], c0), coarse_blend);
#endif
    ink = vec4(f0.b * (1.0 - r), f0.a, 0.0, 1.0);
}
#endif
