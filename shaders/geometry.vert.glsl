#version 330 core
// Geometry pass, vertex stage: the mesh into view space. The mesh is already in world
// coordinates (no model matrix); u_view is world -> view (rigid), u_proj view -> clip.
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec4 a_tangent;   // xyz + handedness; (0,0,0,0) when the mesh has none
layout(location = 3) in vec2 a_uv;        // (0,0) when the mesh has none

uniform mat4 u_view;
uniform mat4 u_proj;

out vec3 v_position;  // view space
out vec3 v_normal;    // view space
out vec4 v_tangent;   // view space xyz, w = 1 when the mesh gave tangents
out vec2 v_uv;

void main()
{
    vec4 p = u_view * vec4(a_position, 1.0);
    v_position = p.xyz;
    mat3 r = mat3(u_view);   // rigid: its own inverse-transpose
    v_normal = r * a_normal;
    v_tangent = vec4(r * a_tangent.xyz, dot(a_tangent.xyz, a_tangent.xyz) > 0.0 ? 1.0 : 0.0);
    v_uv = a_uv;
    gl_Position = u_proj * p;
}
