// The structure-id image of picking (passes/picking.py): per pixel, the index + 1 of the structure a click there
// picks. An opaque-looking structure's nearest surface wins over any see-through one; among see-through
// structures the first surface the line of sight leaves wins (a back face of a closed mesh, any face of an open
// one), so inside an outlined or translucent context the structure nested in it is picked. The two classes are
// kept apart in the depth buffer: opaque keys in [0, 0.5), see-through ones in [0.5, 1).

#if defined VERTEX_SHADER
uniform mat4 view;
uniform mat4 projection;
in vec3 in_position;
void main() {
    gl_Position = projection * (view * vec4(in_position, 1.0));
}
#endif

#if defined FRAGMENT_SHADER
uniform float structure_id;  // the structure's index in the scene + 1 (exact in a float up to 2^24)
uniform bool see_through;
uniform bool closed;
out float frag;
void main() {
    if (see_through && closed && gl_FrontFacing) discard;
    frag = structure_id;
    gl_FragDepth = 0.5 * gl_FragCoord.z + (see_through ? 0.5 : 0.0);
}
#endif
