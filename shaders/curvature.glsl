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
// (docs/PERFORMANCE.md). Where an invocation shades a 2x2 block of samples (PS_AA 2),
// curvature_quad computes the four at once: the two samples of a row (of a column) share
// the taps along it, fetched and decoded once, with the same sums as curvature_at's.
uniform int u_stride;               // samples (curvature.scale * antialias, at least 1)
uniform float u_samples_per_pixel;  // antialias factor
uniform ivec2 u_extent;             // the frame's samples: no tap past them (the planes are
                                    // larger after a larger frame, and hold its samples there)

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
    ivec2 sz = u_extent;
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

#ifdef PS_AA
#if PS_AA == 2
#ifndef PS_CURV_SHARED
#define PS_CURV_SHARED 1
#endif
// The slopes of one normal component along dir at two neighbouring samples a and
// b = a + dir (ta, tb: their taps), each exactly as curv_deriv computes it, where the taps
// are contiguous (u_stride <= 8, so k = j: the program is built with PS_CURV_SHARED 1):
// a's taps at offsets -K..K from a and b's at -K..K from b are the samples from a - K to
// a + K + 1, each fetched and decoded once for both. Each slope sums its taps in the order
// curv_deriv does (k increasing), adding 0 where curv_deriv skips a tap.
vec2 curv_deriv_pair(ivec2 a, ivec2 dir, int comp, CurvTap ta, CurvTap tb)
{
    ivec2 sz = u_extent;
    int taps = min(u_stride, 8);
    float na = 0.0, da = 0.0, nb = 0.0, db = 0.0;
    for (int o = -taps; o <= taps + 1; o++) {
        ivec2 q = a + dir * o;
        if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, sz))) continue;
        CurvTap tq = curv_tap(q);
        bool ua = o != 0 && o <= taps && curv_same_surface(ta, tq);
        bool ub = o != 1 && o >= 1 - taps && curv_same_surface(tb, tq);
        float xa = float(o) / u_samples_per_pixel, xb = float(o - 1) / u_samples_per_pixel;
        na += ua ? xa * (tq.n[comp] - ta.n[comp]) : 0.0;
        da += ua ? xa * xa : 0.0;
        nb += ub ? xb * (tq.n[comp] - tb.n[comp]) : 0.0;
        db += ub ? xb * xb : 0.0;
    }
    return vec2(da > 0.0 ? na / da : 0.0, db > 0.0 ? nb / db : 0.0);
}

// kappa at the four samples of the 2x2 block at base, in the order (0,0), (1,0), (0,1),
// (1,1) (s: their surface texels; a sample off the mesh gets a value that is not used).
vec4 curvature_quad(ivec2 base, uvec2 s00, uvec2 s10, uvec2 s01, uvec2 s11)
{
#if PS_CURV_SHARED
    CurvTap t[4];
    uvec2 s[4] = uvec2[4](s00, s10, s01, s11);
    for (int k = 0; k < 4; k++) {
        ivec2 c = base + ivec2(k & 1, k >> 1);
        t[k].p = surface_position(s[k], c);
        t[k].n = surface_normal_xy(s[k]);
        t[k].on = true;
    }
    vec2 x0 = curv_deriv_pair(base, ivec2(1, 0), 0, t[0], t[1]);
    vec2 x1 = curv_deriv_pair(base + ivec2(0, 1), ivec2(1, 0), 0, t[2], t[3]);
    vec2 y0 = curv_deriv_pair(base, ivec2(0, 1), 1, t[0], t[2]);
    vec2 y1 = curv_deriv_pair(base + ivec2(1, 0), ivec2(0, 1), 1, t[1], t[3]);
    return 0.5 * (vec4(x0, x1) + vec4(y0.x, y1.x, y0.y, y1.y));
#else
    return vec4(curvature_at(base, s00), curvature_at(base + ivec2(1, 0), s10),
                curvature_at(base + ivec2(0, 1), s01), curvature_at(base + ivec2(1, 1), s11));
#endif
}
#endif
#endif
