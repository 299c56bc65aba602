// The translucent fills of deferred structures (deferred_fill.glsl) in one pass instead of one pass per layer
// of depth peeling: each such structure shows only its own nearest layer, so the layers of a sample are the
// structures that cover it, nearest first. Per sample the shader gathers each structure's own depth (from the
// own-depth sources, as layer_count.glsl reads them), keeps the MAX_LAYERS nearest in front of the opaque
// surfaces, and composites them front to back with the line layer's line at its depth: the same order, ties
// and colours as peel() in passes/peeling.py. Colours come from the storage that pack_layers.glsl filled.

#if defined VERTEX_SHADER
#include "fullscreen.glsl"
#endif

#if defined FRAGMENT_SHADER
#include "samples.glsl"
#include "shading.glsl"
uniform SAMPLER sources[SOURCES];  // and the padding, whose channels are all 0
uniform vec4 channels[SOURCES];
uniform ivec2 shifts[SOURCES];
uniform ivec4 rects[SOURCES];
#include "placement.glsl"
uniform SAMPLER opaque_depth;
#if defined LINES
uniform SAMPLER line_colour;  // premultiplied
uniform SAMPLER line_depth;
#endif
uniform mat4 projection;
uniform ivec2 members[SOURCES];  // the table's rows of each source's structures: first, end
struct Layered {
    ivec4 box;      // x0, y0, x1, y1 (exclusive)
    ivec4 where;    // its source, its offset in `texels`, the width of its box
    vec4 ink;       // line colour, opacity
    vec4 depths;    // setback (plan's tie, eye units), same_layer (eye units), eye range
};  // in the order of the sources
layout(std430, binding = 2) readonly buffer Table { Layered table[]; };
layout(std430, binding = 3) readonly buffer Layers { uvec2 texels[]; };
#include "occlusion.glsl"
out vec4 frag;

uvec2 texel(Layered s, ivec2 p) {
    return texels[s.where.y + (p.y - s.box.y) * s.where.z + (p.x - s.box.x)];
}

// the eye distance of the layer a texel shows (pack_layers.glsl), 0 off the structure
float layer_of(Layered s, uvec2 t) {
    float u = float(t.y >> 16u);
    return u > 0.0 ? mix(s.depths.z, s.depths.w, (u - 1.0) / 65534.0) : 0.0;
}

// deferred_fill.glsl's colour: the shading and ink of the texel at the pixel or, multisampled at an edge where
// the pixel centre lies off this layer, of the neighbour nearest it
vec4 colour(Layered s, ivec2 px, float eye) {
    uvec2 t = texel(s, px);
#if defined MULTISAMPLE
    float g = layer_of(s, t);
    if (abs(g - eye) > s.depths.y) {
        float best = g > 0.0 ? abs(g - eye) : 1e30;
        uvec2 nearest = t;
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
                ivec2 q = clamp(px + ivec2(dx, dy), s.box.xy, s.box.zw - 1);
                if (q == px) continue;
                uvec2 there = texel(s, q);
                float h = layer_of(s, there);
                if (h > 0.0 && abs(h - eye) < best) { best = abs(h - eye); nearest = there; }
            }
        if (best == 1e30) return vec4(0.0);
        t = nearest;
    }
#endif
    return ink_over(unpackUnorm4x8(t.x), unpackUnorm2x16(t.y).x, s.ink.rgb) * s.ink.a;
}

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    float opaque = AT(opaque_depth, px).r;
    // per source: the depth of the layer its structure shows here (2: none), that structure's row and eye
    // distance; in constant-indexed arrays, which the unrolled loops keep in registers
    float depth[SOURCES];
    float eye[SOURCES];
    int row[SOURCES];
    for (int i = 0; i < SOURCES; ++i) {
#if defined PLACED
        eye[i] = in_rect(px, rects[i]) ? dot(AT(sources[i], px + shifts[i]), channels[i]) : 0.0;
#else
        eye[i] = dot(AT(sources[i], px), channels[i]);
#endif
        depth[i] = 2.0;
        row[i] = members[i].x;
        if (eye[i] <= 0.0) continue;
        // the structure of this source's group that lies here (their boxes lie apart)
        for (int m = members[i].x + 1; m < members[i].y && !in_rect(px, table[row[i]].box); ++m) row[i] = m;
        // set back by its place in the scene (deferred_fill.glsl's tie_depth), so coincident parts keep its order
        vec4 clip = projection * vec4(0.0, 0.0, -(eye[i] + table[row[i]].depths.x), 1.0);  // no x, y in the row
        float d = 0.5 * clip.z / clip.w + 0.5;
        if (d < opaque) depth[i] = d;
    }
    vec4 sum = vec4(0.0);
#if defined LINES
    vec4 line = AT(line_colour, px);
    float line_at = line.a > 0.0 ? AT(line_depth, px).r : 2.0;
#endif
    // the layers nearest first, as peel() takes them (distinct setbacks leave no two at one depth)
    float last = -1.0;
    for (int k = 0; k < MAX_LAYERS; ++k) {
        float d = 2.0, e = 0.0;
        int r = 0;
        for (int i = 0; i < SOURCES; ++i)
            if (depth[i] > last && depth[i] < d) {
                d = depth[i];
                e = eye[i];
                r = row[i];
            }
        if (d >= 2.0) break;
        last = d;
#if defined LINES
        // a line goes over the fill it lies on (line_layer.glsl's depth test "<=")
        if (line_at <= d) {
            sum += (1.0 - sum.a) * line;
            line_at = 2.0;
        }
#endif
        sum += (1.0 - sum.a) * colour(table[r], px, e) * unoccluded_sample(px, e);
    }
#if defined LINES
    if (line_at < 2.0) sum += (1.0 - sum.a) * line;
#endif
    if (sum.a <= 0.0) discard;
    frag = sum;
}
#endif
