// Copies a (multisampled) premultiplied layer onto the bound target under the current blend function,
// sample by sample, so depth peeling keeps its antialiasing.

#if defined VERTEX_SHADER
void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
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
