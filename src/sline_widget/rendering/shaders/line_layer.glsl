// Composites the line layer (passes/lines.py line_layer: every line of the frame, the nearest per sample, with its
// depth) into the place it belongs among translucent fills: with SPLIT only the part behind, or only the part
// not behind, the one translucent structure's nearest layer (its eye distance in SPLIT_CHANNEL); with PEEL
// the part behind the previous peel layer, the depth test keeping what lies in front of this one.

#if defined VERTEX_SHADER
#include "fullscreen.glsl"
#endif

#if defined FRAGMENT_SHADER
#include "samples.glsl"
uniform SAMPLER line_colour;  // premultiplied
uniform SAMPLER line_depth;
#if defined SPLIT
uniform SAMPLER split_depth;
uniform ivec2 split_shift;  // where the structure's group lies in split_depth
uniform ivec4 split_rect;
#include "placement.glsl"
uniform bool split_behind;
uniform float split_tolerance;  // eye units
uniform mat4 projection;
#endif
#if defined PEEL
uniform SAMPLER previous_depth;
uniform bool first_layer;
#endif
out vec4 frag;
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 colour = AT(line_colour, px);
    if (colour.a <= 0.0) discard;
    float depth = AT(line_depth, px).r;
#if defined SPLIT
#if defined SPLIT_PLACED
    float eye = in_rect(px, split_rect) ? AT(split_depth, px + split_shift).SPLIT_CHANNEL : 0.0;
#else
    float eye = AT(split_depth, px).SPLIT_CHANNEL;
#endif
    bool behind = false;
    if (eye > 0.0) {
        vec4 clip = projection * vec4(0.0, 0.0, -(eye + split_tolerance), 1.0);  // the depth row ignores x, y
        behind = depth > 0.5 * clip.z / clip.w + 0.5;
    }
    if (behind != split_behind) discard;
#endif
#if defined PEEL
    if (!first_layer && depth <= AT(previous_depth, px).r) discard;
#endif
    gl_FragDepth = depth;
    frag = colour;
}
#endif
