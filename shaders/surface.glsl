// The surface plane's texel (an RG32UI sample of the G-buffer), shared by the geometry
// pass that writes it and the shading pass that reads it (with curvature.glsl); inserted
// by core/render.c after the #version line (and the feature defines) of those shaders.
//   x: the view depth d = -z (> 0 on the mesh: z <= -near) as float bits, with the sign
//      bit set when the normal's z is negative; 0 off the mesh (the plane is cleared to 0)
//   y: the unit normal's x and y as two snorm16 (x in the low half)
// The view-space position is rebuilt from d and the sample's centre on screen (the
// projection is symmetric: x = ndc.x * half_w, times d in perspective), so a sample costs
// 8 bytes where the position and normal planes took 24. The normal's z is
// sqrt(1 - x^2 - y^2) with the stored sign: x and y are within 1.5e-5 of the geometry
// pass's normal, z within 4.3e-5 / (2 |z|) and 6.6e-3 at worst (|z| near 0: a surface
// seen edge-on), where the half floats of a normal plane were within 2.4e-4 anywhere.

uvec2 surface_pack(float depth, vec3 n)
{
    ivec2 q = ivec2(round(clamp(n.xy, -1.0, 1.0) * 32767.0));
    return uvec2(floatBitsToUint(depth) | (n.z < 0.0 ? 0x80000000u : 0u),
                 uint(q.x & 0xffff) | (uint(q.y) << 16));
}

// Read side: u_surface = the plane, u_unproject = (2 half_w / width, 2 half_h / height,
// -half_w, -half_h) of the sample grid, u_ortho_surface = the camera is orthographic.
// surface_at reads a texel: through an image (u_surface_image, an imageLoad) where
// core/render.c defines PS_IMAGE 1 (the context lists ARB_shader_image_load_store), else with
// texelFetch. The same bits either way; on llvmpipe an imageLoad costs less than a
// texelFetch, which goes through the sampler's code (docs/PERFORMANCE.md, "Changes").
#ifndef PS_IMAGE
#define PS_IMAGE 0
#endif
uniform usampler2D u_surface;
uniform vec4 u_unproject;
uniform bool u_ortho_surface;
#if PS_IMAGE
layout(rg32ui) readonly uniform uimage2D u_surface_image;
uvec2 surface_at(ivec2 q) { return imageLoad(u_surface_image, q).xy; }
#else
uvec2 surface_at(ivec2 q) { return texelFetch(u_surface, q, 0).xy; }
#endif

bool surface_on(uvec2 s) { return s.x != 0u; }

vec3 surface_position(uvec2 s, ivec2 q)
{
    float d = uintBitsToFloat(s.x & 0x7fffffffu);
    vec2 xy = (vec2(q) + 0.5) * u_unproject.xy + u_unproject.zw;
    return vec3(u_ortho_surface ? xy : xy * d, -d);
}

vec2 surface_normal_xy(uvec2 s)
{
    return vec2(float(int(s.y << 16) >> 16), float(int(s.y) >> 16)) / 32767.0;
}

vec3 surface_normal(uvec2 s)
{
    vec2 xy = surface_normal_xy(s);
    float z = sqrt(max(1.0 - dot(xy, xy), 0.0));
    return normalize(vec3(xy, s.x >= 0x80000000u ? -z : z));
}
