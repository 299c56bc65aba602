// Hidden-line illustration (Structure.occlusion, passes/occlusion.py): per sample, the eye distance of the
// nearest occluding surface (R, 0 where none) and how much it occludes (G). What lies farther than
// occlusion_tolerance behind it fades toward the page by that much, so at 1 only the page shows there; the
// occluder's own surface and lines, at or in front of it, stay. `unoccluded` averages the pixel's samples (a
// pass that shades once per pixel keeps the occluder's edge smooth): `slope`, the fragment's change of eye
// distance per pixel (fwidth), widens the tolerance, since the samples lie off the pixel centre where `eye` was
// taken; `unoccluded_sample` reads this sample (in a pass that shades per sample).
#if defined OCCLUSION
#if OCCLUSION > 1
uniform sampler2DMS occluders;
#else
uniform sampler2D occluders;
#endif
uniform float occlusion_tolerance;  // eye units
float kept_at(ivec2 px, int s, float eye, float tolerance) {
    vec2 o = texelFetch(occluders, px, s).rg;
    return o.x > 0.0 && eye > o.x + tolerance ? 1.0 - o.y : 1.0;
}
float unoccluded(ivec2 px, float eye, float slope) {
    float kept = 0.0;
    for (int s = 0; s < OCCLUSION; ++s) kept += kept_at(px, s, eye, occlusion_tolerance + (OCCLUSION > 1 ? slope : 0.0));
    return kept / float(OCCLUSION);
}
#if OCCLUSION > 1
#define unoccluded_sample(px, eye) kept_at(px, gl_SampleID, eye, occlusion_tolerance)
#else
#define unoccluded_sample(px, eye) kept_at(px, 0, eye, occlusion_tolerance)
#endif
#else
#define unoccluded(px, eye, slope) 1.0
#define unoccluded_sample(px, eye) 1.0
#endif
