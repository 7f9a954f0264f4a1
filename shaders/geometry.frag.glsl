#version 330 core
// Geometry pass, fragment stage: the G-buffer. Normals face the viewer (back faces of
// open meshes are flipped) so every visible point shades like a front face. The surface
// plane packs what the curvature pass reads at each of its taps into one texel: the
// view-space position's bits and the normal's x and y as two snorm16, so that a tap costs
// one fetch instead of two (docs/PERFORMANCE.md).
in vec3 v_position;
in vec3 v_normal;
in vec4 v_tangent;
in vec2 v_uv;

layout(location = 0) out vec4 o_normal;    // view-space unit normal, a = 1 on the mesh
layout(location = 1) out vec4 o_tangent;   // view-space mesh tangent (xyz), a = 1 if any
layout(location = 2) out uvec4 o_surface;  // floatBitsToUint(view-space position) (xyz), snorm16 n.x | n.y << 16 (w);
                                           // cleared to 0: z = +0.0 off the mesh (z < 0 on it: near > 0)
layout(location = 3) out vec2 o_uv;        // the mesh's UVs (for masks)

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
    vec3 t = v_tangent.xyz;
    float has_t = 0.0;
    if (v_tangent.w > 0.5 && dot(t, t) > 1e-12) {
        t = normalize(t - dot(t, n) * n);   // re-orthogonalise after interpolation
        has_t = 1.0;
    }
    o_normal = vec4(n, 1.0);
    o_tangent = vec4(t, has_t);
    ivec2 q = ivec2(round(clamp(n.xy, -1.0, 1.0) * 32767.0));
    o_surface = uvec4(floatBitsToUint(v_position), uint(q.x & 0xffff) | (uint(q.y) << 16));
    o_uv = v_uv;
}
