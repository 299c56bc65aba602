// The fill of one translucent hatched structure from its preparation pass (seeds.glsl with DEFERRED): the
// shading of its nearest layer and the ink of the line search, composited as the forward fill does
// (surface.glsl), at the layer's own depth so opaque structures and lines in front still hide it.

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
out vec4 frag;
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec2 ink = texelFetch(ink_tex, px, 0).rg;
    if (ink.g <= 0.0) discard;
    vec4 clip = projection * vec4(0.0, 0.0, -ink.g, 1.0);  // the depth row does not depend on x, y
    gl_FragDepth = 0.5 * clip.z / clip.w + 0.5;
    frag = ink_over(texelFetch(shading_tex, px, 0), ink.r, line_color) * opacity;
}
#endif
