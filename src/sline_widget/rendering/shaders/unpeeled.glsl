// Depth peeling's stop rule: per structure, whether any of its samples still lies behind the layer before and
// in front of the opaque surfaces when a layer is drawn, and the box of pixels those lie in. Marked before the
// depth test (a shader that writes memory runs for every fragment the depth test may still reject), so a
// structure sits out the layers after one where it marked nothing, and draws the next ones only within its box.
// A layer's depth comes back from the 24-bit depth texture rounded either way: a sample is behind the layer
// before only beyond two steps of it, so a rounded-down layer is not peeled again (it was, at random samples,
// and hid the layer behind it: speckle where translucent structures overlap). The structures' tie offsets
// (deferred_fill.glsl) are 16 steps.
const float PEELED_SLACK = 2.0 / 16777215.0;
struct Unpeeled { uint left; uint x0; uint y0; uint x1; uint y1; };
layout(std430, binding = 0) buffer UnpeeledSamples { Unpeeled unpeeled[]; };
uniform int structure_index;
void mark_unpeeled() {
    uvec2 p = uvec2(gl_FragCoord.xy);
    // read without a lock: the box only grows, so a stale copy only lets through an atomic that was not needed
    Unpeeled seen = unpeeled[structure_index];
    if (seen.left == 0u) unpeeled[structure_index].left = 1u;
    if (p.x < seen.x0) atomicMin(unpeeled[structure_index].x0, p.x);
    if (p.y < seen.y0) atomicMin(unpeeled[structure_index].y0, p.y);
    if (p.x > seen.x1) atomicMax(unpeeled[structure_index].x1, p.x);
    if (p.y > seen.y1) atomicMax(unpeeled[structure_index].y1, p.y);
}
