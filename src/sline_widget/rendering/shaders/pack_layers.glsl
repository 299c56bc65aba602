// A deferred structure's part of its hatching group's preparation (shading) and ink textures, copied into the
// frame's storage of layers (passes/peeling.py sort_layers) at its offset there, row by row within its box on
// screen: so one pass can read every translucent structure, which a texture unit each would not allow (the
// HuBMAP liver has 20 hatching groups).

#if defined VERTEX_SHADER
#include "fullscreen.glsl"
#endif

#if defined FRAGMENT_SHADER
uniform sampler2D shading_tex;  // RGB Phong colour, A O_pm
uniform sampler2D ink_tex;      // R ink, G eye distance of the layer (0 off the structure)
uniform ivec4 box;              // x0, y0, x1, y1 (exclusive): where the structure lies on screen
uniform int offset;             // its first texel in `texels`
uniform vec2 eye_range;         // the eye distances its surface can have: the layer's in 16 bits across them
layout(std430, binding = 3) writeonly buffer Layers { uvec2 texels[]; };
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 shading = texelFetch(shading_tex, px, 0);
    vec2 ink = texelFetch(ink_tex, px, 0).rg;
    // 8 bytes a texel, so the layers of a 2400 × 1800 export of the liver fit in 150 MB: the shading in 8 bits
    // as the frame keeps it; the eye distance to 1/65534 of the structure's depth, far finer than the
    // same_layer test it is for (sorted_layers.glsl), 0 off the structure
    float at = clamp((ink.g - eye_range.x) / (eye_range.y - eye_range.x), 0.0, 1.0);
    float layer = ink.g > 0.0 ? (1.0 + 65534.0 * at) / 65535.0 : 0.0;
    texels[offset + (px.y - box.y) * (box.z - box.x) + (px.x - box.x)] =
        uvec2(packUnorm4x8(shading), packUnorm2x16(vec2(ink.r, layer)));
}
#endif
