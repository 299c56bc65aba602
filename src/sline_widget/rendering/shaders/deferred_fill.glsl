// The fill of a translucent hatched structure from its preparation pass (seeds.glsl with DEFERRED): the
// shading of its nearest layer and the ink of the line search, composited as the forward fill does
// (surface.glsl), at the layer's own depth so opaque structures and lines in front still hide it. With PEEL,
// its part of one layer of depth peeling (surface.glsl's PEEL): only where that layer lies behind the previous
// layer and in front of the opaque surfaces.

#if defined VERTEX_SHADER
#include "fullscreen.glsl"
#endif

#if defined FRAGMENT_SHADER
#include "shading.glsl"
uniform sampler2D shading_tex;  // RGB Phong colour, A O_pm
uniform sampler2D ink_tex;      // R ink, G eye distance of the layer (0 off the structure)
uniform mat4 projection;
uniform vec3 line_color;
uniform float opacity;
#if defined PEEL
uniform sampler2D opaque_depth;
uniform sampler2D previous_depth;
uniform bool first_layer;
#include "unpeeled.glsl"
#endif
out vec4 frag;
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec2 ink = texelFetch(ink_tex, px, 0).rg;
    if (ink.g <= 0.0) discard;
    vec4 clip = projection * vec4(0.0, 0.0, -ink.g, 1.0);  // the depth row does not depend on x, y
    float depth = 0.5 * clip.z / clip.w + 0.5;
#if defined PEEL
    // computed alike in every layer, so the layer already peeled has bit-identical depth and goes
    if (depth >= texelFetch(opaque_depth, px, 0).r) discard;
    if (!first_layer && depth <= texelFetch(previous_depth, px, 0).r) discard;
    mark_unpeeled();
#endif
    gl_FragDepth = depth;
    frag = ink_over(texelFetch(shading_tex, px, 0), ink.r, line_color) * opacity;
}
#endif
