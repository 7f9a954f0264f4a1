#version 330 core
// Curvature pass: the view-centered mean curvature kappa of Radiance Scaling (Vergne et
// al. 2010) from the screen-space normal field:
//     kappa = ( d n_x / d x + d n_y / d y ) / 2
// with x, y in OUTPUT pixels, so kappa = 1/r for a sphere whose radius is r pixels on
// screen: positive on convex parts, negative on concave ones, larger as an object gets
// smaller on screen (the paper's automatic level of detail). The derivatives are
// least-squares slopes over a half-width of u_stride samples (see deriv); one-sided
// across depth discontinuities and the silhouette, 0 where no neighbour is on the same
// surface. Every tap reads one 8-byte texel of the surface plane (surface.glsl, inserted
// by core/render.c after the #version line): the depth and the normal's x and y.
uniform usampler2D u_surface;
uniform int u_stride;        // samples (curvature.scale * antialias, at least 1)
uniform float u_samples_per_pixel;  // antialias factor

out float o_kappa;

struct Tap { vec3 p; vec2 n; bool on; };

Tap tap(ivec2 q)
{
    uvec2 s = texelFetch(u_surface, q, 0).xy;
    Tap t;
    t.p = surface_position(s, q);
    t.n = surface_normal_xy(s);
    t.on = surface_on(s);
    return t;
}

bool same_surface(Tap c, Tap n)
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
float deriv(ivec2 c, ivec2 dir, int comp, Tap tc)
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
        Tap tq = tap(q);
        if (!same_surface(tc, tq)) continue;
        float x = float(k) / u_samples_per_pixel;   // output pixels
        num += x * (tq.n[comp] - tc.n[comp]);
        den += x * x;
    }
    return den > 0.0 ? num / den : 0.0;
}

void main()
{
    ivec2 c = ivec2(gl_FragCoord.xy);
    Tap tc = tap(c);
    if (!tc.on) { o_kappa = 0.0; return; }
    o_kappa = 0.5 * (deriv(c, ivec2(1, 0), 0, tc) + deriv(c, ivec2(0, 1), 1, tc));
}
