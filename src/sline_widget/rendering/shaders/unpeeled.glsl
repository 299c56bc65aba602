// Depth peeling's stop rule: per structure, whether any of its samples still lies behind the layer before and
// in front of the opaque surfaces when a layer is drawn, and the box of pixels those lie in. Marked before the
// depth test (a shader that writes memory runs for every fragment the depth test may still reject), so a
// structure sits out the layers after one where it marked nothing, and draws the next ones only within its box.
// a layer stored in the 24-bit depth buffer comes back rounded by up to half a step: a fill that computes its depth
// (gl_FragCoord.z, or gl_FragDepth from its own depth) is the layer before where it lies within two steps of it
const float PEELED = 1.0 / 8388608.0;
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
