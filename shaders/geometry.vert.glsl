#version 330 core
// Geometry pass, vertex stage: the mesh into view space. The mesh is already in world
// coordinates (no model matrix); u_view is world -> view (rigid), u_proj view -> clip.
// PS_G_TANGENT and PS_G_UV (core/render.c defines them, 0 or 1; undefined: 1) say whether
// the tangents and the UVs are passed on: a style that reads neither gets a program whose
// triangles carry two varyings (the depth and the normal) instead of four, which is the
// per-triangle set-up that llvmpipe pays on large meshes (docs/PERFORMANCE.md).
#ifndef PS_G_TANGENT
#define PS_G_TANGENT 1
#endif
#ifndef PS_G_UV
#define PS_G_UV 1
#endif
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec4 a_tangent;   // xyz + handedness; (0,0,0,0) when the mesh has none
layout(location = 3) in vec2 a_uv;        // (0,0) when the mesh has none

uniform mat4 u_view;
uniform mat4 u_proj;

out float v_depth;    // view depth, -z
out vec3 v_normal;    // view space
#if PS_G_TANGENT
out vec4 v_tangent;   // view space xyz, w = 1 when the mesh gave tangents
#endif
#if PS_G_UV
out vec2 v_uv;
#endif

void main()
{
    vec4 p = u_view * vec4(a_position, 1.0);
    v_depth = -p.z;
    mat3 r = mat3(u_view);   // rigid: its own inverse-transpose
    v_normal = r * a_normal;
#if PS_G_TANGENT
    v_tangent = vec4(r * a_tangent.xyz, dot(a_tangent.xyz, a_tangent.xyz) > 0.0 ? 1.0 : 0.0);
#endif
#if PS_G_UV
    v_uv = a_uv;
#endif
    gl_Position = u_proj * p;
}
