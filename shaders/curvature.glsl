// The curvature kappa at a sample, for the shading pass (inserted by core/render.c after
// surface.glsl into shade.frag.glsl): the view-centered mean curvature of Radiance
// Scaling (Vergne et al. 2010) from the screen-space normal field,
//     kappa = ( d n_x / d x + d n_y / d y ) / 2
// with x, y in OUTPUT pixels, so kappa = 1/r for a sphere whose radius is r pixels on
// screen: positive on convex parts, negative on concave ones, larger as an object gets
// smaller on screen (the paper's automatic level of detail). The derivatives are
// least-squares slopes over a half-width of u_stride samples (see curv_deriv); one-sided
// across depth discontinuities and the silhouette, 0 where no neighbour is on the same
// surface. Every tap reads one 8-byte texel of the surface plane: the depth and the
// normal's x and y. Computed where the shading needs it rather than in a pass of its own:
// a full-screen pass costs llvmpipe per sample even when its shader does nothing
// (docs/PERFORMANCE.md).
uniform int u_stride;               // samples (curvature.scale * antialias, at least 1)
uniform float u_samples_per_pixel;  // antialias factor

struct CurvTap { vec3 p; vec2 n; bool on; };

CurvTap curv_tap(ivec2 q)
{
    uvec2 s = texelFetch(u_surface, q, 0).xy;
    CurvTap t;
    t.p = surface_position(s, q);
    t.n = surface_normal_xy(s);
    t.on = surface_on(s);
    return t;
}

bool curv_same_surface(CurvTap c, CurvTap n)
{
    if (!n.on) return false;
    vec3 d = n.p - c.p;
    return abs(d.z) <= 3.0 * length(d.xy) + 1e-6;
}

// The slope of one normal component along dir, per output pixel: a least-squares line
// through the centre sample and the same-surface samples at offsets k = +-1..+-K (in
// steps so that K steps span u_stride samples). Central differences at a single offset
// would decouple even and odd samples (a checkerboard in kappa wherever the normal field
// is only piecewise smooth, as over a tessellated mesh); the fit couples them, and takes
// the one-sided slope by itself across a discontinuity.
float curv_deriv(ivec2 c, ivec2 dir, int comp, CurvTap tc)
{
    ivec2 sz = textureSize(u_surface, 0);
    int taps = min(u_stride, 8);
    float step_ = float(u_stride) / float(taps);
    float num = 0.0, den = 0.0;
    for (int j = -taps; j <= taps; j++) {
        if (j == 0) continue;
        int k = int(floor(float(j) * step_ + 0.5));
        ivec2 q = c + dir * k;
        if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, sz))) continue;
        CurvTap tq = curv_tap(q);
        if (!curv_same_surface(tc, tq)) continue;
        float x = float(k) / u_samples_per_pixel;   // output pixels
        num += x * (tq.n[comp] - tc.n[comp]);
        den += x * x;
    }
    return den > 0.0 ? num / den : 0.0;
}

// kappa at sample c, whose surface texel s is on the mesh.
float curvature_at(ivec2 c, uvec2 s)
{
    CurvTap tc;
    tc.p = surface_position(s, c);
    tc.n = surface_normal_xy(s);
    tc.on = true;
    return 0.5 * (curv_deriv(c, ivec2(1, 0), 0, tc) + curv_deriv(c, ivec2(0, 1), 1, tc));
}
