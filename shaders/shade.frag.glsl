#version 330 core
// Shading pass: every enabled layer (one primitive each) evaluated per pixel and
// composited in order over the background, in one draw. The equations are those of
// shared/paper/MODEL.md, mirrored in double precision by core/shading.c:
//   r = reflect(-v, n)   (r~ with anisotropy, eq. 4-5)
//   d = normalize((1 - a) n + a r)                          eq. 1
//   u = clamp(acos(d . l) - tau~, 0, pi), tau~ = tau + mu tanh(kappa chi)   eq. 2, 6
//   I(u) = |beta + (1 - beta) cos u|+ ^ gamma               eq. 3
// beta and gamma come from the CPU (eq. 7-8, limits taken there: flags.x = 1 is the step
// profile). Compositing follows the W3C compositing model (separable blend modes, then
// source-over; "add" is plus-lighter), on premultiplied colour.
#define MAX_LAYERS 16
#define PI 3.14159265358979

struct Layer {
    vec4 a;      // alpha (specularity), tau (rad), beta, gamma
    vec4 b;      // lambda, mu (rad), chi, opacity
    vec4 light;  // xyz: view-space direction towards the light, or position; w: 0 dir, 1 point
    ivec4 flags; // step profile, blend mode, tangents (0 mesh, 1 meridian), geometric term
};

layout(std140) uniform Layers {
    Layer u_layers[MAX_LAYERS];
};
uniform int u_nlayers;
uniform vec4 u_background;       // straight alpha, display space
uniform bool u_orthographic;
uniform vec3 u_up_view;          // world +Y in view space (the meridian axis)
uniform vec3 u_x_view;           // world +X in view space (the axis at the poles)
uniform sampler2D u_normal;
uniform sampler2D u_tangent;
uniform sampler2D u_position;
uniform sampler2D u_kappa;
uniform sampler2DArray u_ramps;  // one 256-texel row per layer: K(u) over u / pi

out vec4 o_color;                // premultiplied

vec3 blend_fn(int mode, vec3 cb, vec3 cs)
{
    if (mode == 2) return cb * cs;               // multiply
    if (mode == 3) return cb + cs - cb * cs;     // screen
    return cs;                                   // alpha (normal)
}

void main()
{
    ivec2 c = ivec2(gl_FragCoord.xy);
    vec4 bg = vec4(u_background.rgb * u_background.a, u_background.a);
    vec4 pos = texelFetch(u_position, c, 0);
    if (pos.w < 0.5) { o_color = bg; return; }
    vec3 n = normalize(texelFetch(u_normal, c, 0).xyz);
    vec4 tm = texelFetch(u_tangent, c, 0);
    float kappa = texelFetch(u_kappa, c, 0).r;
    vec3 v = u_orthographic ? vec3(0.0, 0.0, 1.0) : normalize(-pos.xyz);

    // Meridian tangent: normalize(Y - (Y.n) n), with X at the poles (as shading.c).
    vec3 axis = abs(dot(u_up_view, n)) > 0.9999 ? u_x_view : u_up_view;
    vec3 t_meridian = normalize(axis - dot(axis, n) * n);

    vec4 acc = bg;   // premultiplied
    for (int i = 0; i < u_nlayers; i++) {
        Layer L = u_layers[i];
        float alpha = L.a.x;
        vec3 l = L.light.w > 0.5 ? normalize(L.light.xyz - pos.xyz) : normalize(L.light.xyz);
        vec3 vv = v;
        float lambda = L.b.x;
        vec3 h = l + v;
        if (lambda != 0.0 && alpha > 0.0 && dot(h, h) > 1e-12) {
            h = normalize(h);
            vec3 t = (L.flags.z == 0 && tm.w > 0.5) ? tm.xyz : t_meridian;
            vec3 b = normalize(cross(n, t));
            float eta = (dot(l, v) + 1.0) * 0.5;
            float s = lambda >= 0.0 ? eta / (1.0 - lambda) + (1.0 - eta)
                                    : 1.0 / (eta / (1.0 + lambda) + (1.0 - eta));
            vec3 ht = normalize(s * dot(h, t) * t + (1.0 / s) * dot(h, b) * b + dot(h, n) * n);
            vv = reflect(-l, ht);
        }
        vec3 r = reflect(-vv, n);
        vec3 d = (1.0 - alpha) * n + alpha * r;
        d = dot(d, d) > 1e-12 ? normalize(d) : n;
        float tau = L.a.y + (L.b.y != 0.0 ? L.b.y * tanh(kappa * L.b.z) : 0.0);
        float u = clamp(acos(clamp(dot(d, l), -1.0, 1.0)) - tau, 0.0, PI);
        float I;
        if (L.flags.x != 0) {
            I = u <= 0.0 ? 1.0 : 0.0;
        } else {
            // beta + (1 - beta) cos u, written as 1 - (1 - beta) 2 sin^2(u/2) so that the
            // large |beta| of small cut-offs does not cancel in float.
            float sh = sin(0.5 * u);
            float x = 1.0 - (1.0 - L.a.z) * 2.0 * sh * sh;
            I = x > 0.0 ? pow(x, L.a.w) : 0.0;
        }
        if (L.flags.w != 0) I *= (1.0 - alpha) + alpha * dot(n, l);
        I = clamp(I, 0.0, 1.0);
        vec4 K = texture(u_ramps, vec3((u / PI) * (255.0 / 256.0) + 0.5 / 256.0, 0.5, float(i)));
        float as = I * L.b.w * K.a;
        vec3 cs = K.rgb;
        int mode = L.flags.y;
        if (mode == 1) {               // add (plus-lighter)
            acc = vec4(acc.rgb + as * cs, min(1.0, acc.a + as));
        } else {
            float ab = acc.a;
            vec3 cb = ab > 0.0 ? acc.rgb / ab : vec3(0.0);
            vec3 mixed = (1.0 - ab) * cs + ab * blend_fn(mode, cb, cs);
            acc = vec4(as * mixed + (1.0 - as) * acc.rgb, as + ab * (1.0 - as));
        }
    }
    o_color = clamp(acc, 0.0, 1.0);
}
