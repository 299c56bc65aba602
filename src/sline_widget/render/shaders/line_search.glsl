// Line search (paper §3.4.3, Algorithm 1 in both directions, Eq. 5; ALGORITHMS §6.3): from each pixel,
// follow the screen-space light gradient forward and back until a seed's core or halo is hit; the stroke
// value there, lightened by the contact regions passed through, and the distances walked give the ink.
// Output: R hatch ink O_h·(1 − R), G the eye distance of the layer it was found on (for the fill's check).

#if defined VERTEX_SHADER
#include "fullscreen.glsl"
#endif

#if defined FRAGMENT_SHADER
uniform sampler2D prep;
uniform sampler2D flow;
uniform int max_steps;        // i_max; 1 gives stippling (paper Fig. 10)
uniform float step_length;    // λ, pixels
uniform float tau_w;
uniform float depth_jump;     // an occlusion edge: eye distance changes more than this in one step
out vec4 ink;

void main() {
    ivec2 size = textureSize(flow, 0);
    ivec2 x = ivec2(gl_FragCoord.xy);
    vec4 f0 = texelFetch(flow, x, 0);
    if (f0.a <= 0.0 || f0.b <= 0.0) { ink = vec4(0.0, f0.a, 0.0, 1.0); return; }  // off the mesh, or no hatching
    vec4 p0 = texelFetch(prep, x, 0);
    float own = p0.a >= 2.0 ? p0.b : -1.0;  // S leaves out the seed covering x
    float R[2];
    float I[2];
    for (int s = 0; s < 2; ++s) {
        vec2 prev = f0.xy * (s == 0 ? -1.0 : 1.0);
        vec2 pos = vec2(x) + 0.5;
        float depth = f0.a;
        float tau = 1.0;
        R[s] = 1.0;
        I[s] = float(max_steps);
        for (int i = 1; i <= max_steps; ++i) {
            vec2 dir = texelFetch(flow, ivec2(pos), 0).xy;
            if (dot(dir, prev) < 0.0) dir = -dir;  // k flips across κ_w = 0: keep going the same way
            if (dot(dir, dir) == 0.0) dir = prev;
            pos += step_length * dir;
            prev = dir;
            ivec2 q = ivec2(floor(pos));
            if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, size))) break;
            vec4 fq = texelFetch(flow, q, 0);
            if (fq.a <= 0.0 || abs(fq.a - depth) > depth_jump) break;  // off the mesh or over a contour
            depth = fq.a;
            vec4 pq = texelFetch(prep, q, 0);
            if (pq.a >= 2.0 && pq.b != own) {
                R[s] = tau * pq.r + (1.0 - tau);
                I[s] = float(i);
                break;
            }
            tau *= 1.0 - tau_w * (1.0 - pq.g);
        }
    }
    float r = (R[0] * I[1] + R[1] * I[0]) / (I[0] + I[1]);
    if (p0.a >= 2.0) r = min(r, p0.r);  // the seed itself stays visible
    ink = vec4(f0.b * (1.0 - r), f0.a, 0.0, 1.0);
}
#endif
