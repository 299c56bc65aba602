// Textures of the target's kind, read at the sample this fragment shades: per sample when multisampled
// (MULTISAMPLE), else the one texel.
#if defined MULTISAMPLE
#define SAMPLER sampler2DMS
#define AT(t, p) texelFetch(t, p, gl_SampleID)
#else
#define SAMPLER sampler2D
#define AT(t, p) texelFetch(t, p, 0)
#endif
