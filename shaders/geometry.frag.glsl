#version 330 core
// Geometry pass, fragment stage: the G-buffer. Normals face the viewer (back faces of
// open meshes are flipped) so every visible point shades like a front face. The surface
// plane holds what the curvature and shading passes read of every sample in one 8-byte
// texel (surface.glsl): the view depth and the unit normal; the view-space position is
// rebuilt from the depth and the sample's place on screen (docs/PERFORMANCE.md). The
// tangent and UV planes are written only by the programs built with PS_G_TANGENT and
// PS_G_UV (geometry.vert.glsl), for the styles that read them.
#ifndef PS_G_TANGENT
#define PS_G_TANGENT 1
#endif
#ifndef PS_G_UV
#define PS_G_UV 1
#endif
in float v_depth;
in vec3 v_normal;
#if PS_G_TANGENT
in vec4 v_tangent;
#endif
#if PS_G_UV
in vec2 v_uv;
#endif

layout(location = 0) out uvec2 o_surface;  // surface.glsl; cleared to 0 off the mesh
#if PS_G_TANGENT
layout(location = 1) out vec4 o_tangent;   // view-space mesh tangent (xyz), a = 1 if any
#endif
#if PS_G_UV
layout(location = 2) out vec2 o_uv;        // the mesh's UVs (for masks)
#endif

void main()
{
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;
    // Back faces lose depth ties: near a closed mesh's silhouette the front and back
    // surfaces meet at almost the same depth, and a back face winning a sample there
    // would shade with its (flipped) normal: stray lit samples against a back light.
    // A slope-scaled bias, as glPolygonOffset would give, for back faces only.
    float bias = gl_FrontFacing ? 0.0 : 2.0 * fwidth(gl_FragCoord.z) + 1e-6;
    gl_FragDepth = min(gl_FragCoord.z + bias, 1.0);
#if PS_G_TANGENT
    vec3 t = v_tangent.xyz;
    float has_t = 0.0;
    if (v_tangent.w > 0.5 && dot(t, t) > 1e-12) {
        t = normalize(t - dot(t, n) * n);   // re-orthogonalise after interpolation
        has_t = 1.0;
    }
    o_tangent = vec4(t, has_t);
#endif
    o_surface = surface_pack(v_depth, n);
#if PS_G_UV
    o_uv = v_uv;
#endif
}
