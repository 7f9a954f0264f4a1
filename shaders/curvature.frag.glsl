#version 330 core
// Curvature pass: the view-centered mean curvature kappa of Radiance Scaling (Vergne et
// al. 2010) from the screen-space normal field:
//     kappa = ( d n_x / d x + d n_y / d y ) / 2
// with x, y in OUTPUT pixels, so kappa = 1/r for a sphere whose radius is r pixels on
// screen: positive on convex parts, negative on concave ones, larger as an object gets
// smaller on screen (the paper's automatic level of detail). Central differences at a
// half-width of u_stride samples; one-sided across depth discontinuities and the
// silhouette, 0 where neither side is on the same surface.
uniform sampler2D u_normal;
uniform sampler2D u_position;
uniform int u_stride;        // samples (curvature.scale * antialias, at least 1)
uniform float u_samples_per_pixel;  // antialias factor

out float o_kappa;

bool same_surface(vec4 pc, vec4 pn)
{
    if (pn.w < 0.5) return false;
    vec3 d = pn.xyz - pc.xyz;
    return abs(d.z) <= 3.0 * length(d.xy) + 1e-6;
}

float deriv(ivec2 c, ivec2 dir, int comp, vec4 pc, vec3 nc)
{
    ivec2 sz = textureSize(u_normal, 0);
    ivec2 a = clamp(c + dir * u_stride, ivec2(0), sz - 1);
    ivec2 b = clamp(c - dir * u_stride, ivec2(0), sz - 1);
    vec4 pa = texelFetch(u_position, a, 0), pb = texelFetch(u_position, b, 0);
    bool oka = a != c && same_surface(pc, pa), okb = b != c && same_surface(pc, pb);
    float na = texelFetch(u_normal, a, 0)[comp], nb = texelFetch(u_normal, b, 0)[comp];
    float dist_a = float(abs(a - c).x + abs(a - c).y) / u_samples_per_pixel;
    float dist_b = float(abs(b - c).x + abs(b - c).y) / u_samples_per_pixel;
    if (oka && okb) return (na - nb) / (dist_a + dist_b);
    if (oka) return (na - nc[comp]) / dist_a;
    if (okb) return (nc[comp] - nb) / dist_b;
    return 0.0;
}

void main()
{
    ivec2 c = ivec2(gl_FragCoord.xy);
    vec4 pc = texelFetch(u_position, c, 0);
    if (pc.w < 0.5) { o_kappa = 0.0; return; }
    vec3 nc = texelFetch(u_normal, c, 0).xyz;
    o_kappa = 0.5 * (deriv(c, ivec2(1, 0), 0, pc, nc) + deriv(c, ivec2(0, 1), 1, pc, nc));
}
