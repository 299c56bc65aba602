// One triangle over the whole target, from gl_VertexID alone (no vertex buffer). With ON_SURFACES at the far
// plane, so that a depth test "greater" against a pass's depth buffer keeps only the pixels a surface covers,
// before their fragments run.
void main() {
    vec2 p = vec2((gl_VertexID << 1) & 2, gl_VertexID & 2);
#if defined ON_SURFACES
    gl_Position = vec4(p * 2.0 - 1.0, 1.0, 1.0);
#else
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
#endif
}
