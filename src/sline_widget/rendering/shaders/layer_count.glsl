// How deep the translucent structures stack, from their own nearest surfaces (passes/peeling.py count_layers): each
// source is a texture of structures that lie apart on screen, so a sample holds one layer per source that
// covers it. Per source, the deepest layer any of its samples lies in (1 the nearest; surfaces within rounding or
// the fills' setback (plan.TIE_STEP) of each other count as in front of each other, since the peeling orders them
// by the scene), and per sample
// the nearest surface of all (what the line layer is split by when no two structures overlap).

#if defined VERTEX_SHADER
#include "fullscreen.glsl"
#endif

#if defined FRAGMENT_SHADER
#include "samples.glsl"
uniform SAMPLER sources[SOURCES];  // and the padding, whose channels are all 0
uniform vec4 channels[SOURCES];  // the channel of each source that holds the eye distance (0 off its footprint)
uniform ivec2 shifts[SOURCES];   // where each source's group lies in its texture
uniform ivec4 rects[SOURCES];
#include "placement.glsl"
uniform float tie_window;  // eye units: the fills are set back by up to this (plan.TIE_STEP), so closer counts as a tie
layout(std430, binding = 1) buffer Deepest { uint deepest[]; };
out float nearest;
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    float d[SOURCES];
    float front = 0.0;
    int covering = 0;
    for (int i = 0; i < SOURCES; ++i) {
#if defined PLACED
        d[i] = in_rect(px, rects[i]) ? dot(AT(sources[i], px + shifts[i]), channels[i]) : 0.0;
#else
        d[i] = dot(AT(sources[i], px), channels[i]);
#endif
        if (d[i] > 0.0 && (front == 0.0 || d[i] < front)) front = d[i];
        if (d[i] > 0.0) ++covering;
    }
    nearest = front;
    if (covering < 2) return;  // every source starts at layer 1
    for (int i = 0; i < SOURCES; ++i) {
        if (d[i] <= 0.0) continue;
        uint k = 1u;
        for (int j = 0; j < SOURCES; ++j)
            if (j != i && d[j] > 0.0 && d[j] <= d[i] * (1.0 + 1e-5) + tie_window) ++k;
        // read without a lock first: the value only grows
        if (k > deepest[i]) atomicMax(deepest[i], k);
    }
}
#endif
