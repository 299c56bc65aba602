// Two-sided Phong under a headlight (the Γ = 5 look). Output is premultiplied by alpha.

#if defined VERTEX_SHADER
uniform mat4 view;
uniform mat4 projection;
in vec3 in_position;
in vec3 in_normal;
out vec3 v_position;  // eye space
out vec3 v_normal;    // eye space
void main() {
    vec4 p = view * vec4(in_position, 1.0);
    v_position = p.xyz;
    v_normal = mat3(view) * in_normal;
    gl_Position = projection * p;
}
#endif

#if defined FRAGMENT_SHADER
uniform vec3 color;
uniform float opacity;
uniform bool orthographic;
uniform vec4 light;  // ambient, diffuse, specular, shininess
in vec3 v_position;
in vec3 v_normal;
out vec4 frag;
void main() {
    vec3 n = normalize(v_normal);
    vec3 v = orthographic ? vec3(0.0, 0.0, 1.0) : normalize(-v_position);
    // open surfaces show their inside: light the side that faces the eye
    if (!gl_FrontFacing) n = -n;
    float diffuse = max(dot(n, v), 0.0);
    float specular = pow(max(dot(reflect(-v, n), v), 0.0), light.w);
    vec3 c = color * (light.x + light.y * diffuse) + light.z * specular;
    frag = vec4(min(c, vec3(1.0)) * opacity, opacity);
}
#endif
