// Copies a (multisampled) premultiplied layer onto the bound target under the current blend function,
// sample by sample, so depth peeling keeps its antialiasing.

#if defined VERTEX_SHADER
#include "fullscreen.glsl"
#endif

#if defined FRAGMENT_SHADER
#if defined MULTISAMPLE
uniform sampler2DMS source;
#define SOURCE texelFetch(source, ivec2(gl_FragCoord.xy), gl_SampleID)
#else
uniform sampler2D source;
#define SOURCE texelFetch(source, ivec2(gl_FragCoord.xy), 0)
#endif
out vec4 frag;
void main() {
    frag = SOURCE;
}
#endif
