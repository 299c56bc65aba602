// The per-vertex attributes the view-dependent fields are computed from (SurfaceFields, uploaded once).
in vec3 in_position;
in vec3 in_field_normal;  // the (optionally smoothed) normal the curvature belongs to
in vec2 in_curvature;     // k1, k2
in vec3 in_e1;
in vec4 in_dcurv;         // C111, C112, C122, C222 in the (e1, e2) frame
