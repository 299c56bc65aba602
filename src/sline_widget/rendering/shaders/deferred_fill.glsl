// The fill of a translucent hatched structure from its preparation pass (seeds.glsl with DEFERRED): the
// shading of its nearest layer and the ink of the line search, composited as the forward fill does
// (surface.glsl), at the layer's own depth so opaque structures and lines in front still hide it. With PEEL,
// its part of one layer of depth peeling (surface.glsl's PEEL): only where that layer lies behind the previous
// layer and in front of the opaque surfaces.
//
// With MULTISAMPLE, per sample: which samples the layer covers and at which depth comes from the structure's
// multisampled own depth, its colour from the single-sampled preparation pass at the pixel centre, or, at an
// edge where the centre lies off the layer, from a neighbouring texel on it. So a multisampled frame shades
// each hatched structure once per pixel and rasterises its mesh for no peel layer.

#if defined VERTEX_SHADER
#include "fullscreen.glsl"
#endif

#if defined FRAGMENT_SHADER
#include "shading.glsl"
#include "samples.glsl"
uniform sampler2D shading_tex;  // RGB Phong colour, A O_pm
uniform sampler2D ink_tex;      // R ink, G eye distance of the layer (0 off the structure)
uniform mat4 projection;
uniform vec3 line_color;
uniform float opacity;
#if defined MULTISAMPLE
uniform sampler2DMS own_depth;  // the structure's nearest surface per sample (eye distance in OWN_CHANNEL)
uniform ivec2 own_shift;        // where its group lies in own_depth
uniform ivec4 own_rect;
#include "placement.glsl"
uniform float same_layer;       // eye units: a texel of the preparation pass shows the sample's layer
const ivec2 AROUND[8] = ivec2[8](ivec2(-1, -1), ivec2(0, -1), ivec2(1, -1), ivec2(-1, 0), ivec2(1, 0),
                                 ivec2(-1, 1), ivec2(0, 1), ivec2(1, 1));
#endif
// eye units its layer is set back by (plan.TIE_STEP): coincident surfaces keep the scene's order, as the
// forward fill's (surface.glsl)
uniform float tie_depth;
#include "occlusion.glsl"
#if defined PEEL
uniform SAMPLER opaque_depth;
uniform SAMPLER previous_depth;
uniform bool first_layer;
#include "unpeeled.glsl"
#endif
out vec4 frag;
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
#if defined MULTISAMPLE
#if defined OWN_PLACED
    float eye = in_rect(px, own_rect) ? texelFetch(own_depth, px + own_shift, gl_SampleID).OWN_CHANNEL : 0.0;
#else
    float eye = texelFetch(own_depth, px, gl_SampleID).OWN_CHANNEL;
#endif
    if (eye <= 0.0) discard;
    ivec2 at = px;
    vec2 ink = texelFetch(ink_tex, px, 0).rg;
    if (abs(ink.g - eye) > same_layer) {
        // the texel of the 3 × 3 around that lies nearest the sample's layer (an edge sample takes its colour
        // from the surface next to it, as a pixel-rate shader would from the surface it covers)
        float best = ink.g > 0.0 ? abs(ink.g - eye) : 1e30;
        ivec2 last = textureSize(ink_tex, 0) - 1;
        for (int i = 0; i < 8; ++i) {
            ivec2 q = clamp(px + AROUND[i], ivec2(0), last);
            vec2 there = texelFetch(ink_tex, q, 0).rg;
            if (there.g > 0.0 && abs(there.g - eye) < best) { best = abs(there.g - eye); at = q; ink = there; }
        }
        if (best == 1e30) discard;
    }
#else
    ivec2 at = px;
    vec2 ink = texelFetch(ink_tex, px, 0).rg;
    if (ink.g <= 0.0) discard;
    float eye = ink.g;
#endif
    vec4 clip = projection * vec4(0.0, 0.0, -(eye + tie_depth), 1.0);  // the depth row does not depend on x, y
    float depth = 0.5 * clip.z / clip.w + 0.5;
#if defined PEEL
    // computed alike in every layer, so the layer already peeled goes: up to the rounding of the 24-bit depth it
    // was stored in (compared as it was computed, half of it came back as the next layer: speckle behind a
    // translucent structure)
    if (depth >= AT(opaque_depth, px).r) discard;
    if (!first_layer && depth <= AT(previous_depth, px).r + PEELED) discard;
    mark_unpeeled();
#endif
    gl_FragDepth = depth;
#if defined MULTISAMPLE
    float kept = unoccluded_sample(px, eye);
#else
    float kept = unoccluded(px, eye, 0.0);
#endif
    frag = ink_over(texelFetch(shading_tex, at, 0), ink.r, line_color) * (opacity * kept);
}
#endif
