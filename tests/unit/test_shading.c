/* test_shading.c — the model's math against closed forms (MODEL.md, eq. 3, 7, 8): beta,
 * gamma, I(c) = 0, the inflection at f, the classic cases, the limits, a dense (f, c)
 * grid free of NaN and Inf, and the reference evaluator's geometric identities. */
#include "testutil.h"

#include <math.h>

#include "shading.h"

#define DEG (M_PI / 180.0)

static void test_beta_gamma_closed_forms(void **state)
{
    (void)state;
    for (double c = 5; c <= 180; c += 5)
        for (double f = 1; f <= c && f < 180; f += 7) {
            shading_profile p = shading_profile_make(f * DEG, c * DEG);
            double cb = -cos(c * DEG) / (1 - cos(c * DEG));
            double cg = (1 - cos(c * DEG) * cos(f * DEG)) / (sin(f * DEG) * sin(f * DEG));
            assert_false(p.step);
            assert_true(fabs(p.beta - cb) <= 1e-9 * fmax(1, fabs(cb)));
            assert_true(fabs(p.gamma - cg) <= 1e-9 * fmax(1, fabs(cg)));
        }
}

/* I(c) = 0 (the cut-off), and I > 0 just before it. */
static void test_intensity_vanishes_at_cutoff(void **state)
{
    (void)state;
    for (double c = 10; c < 180; c += 10)
        for (double f = 5; f <= c; f += 10) {
            shading_profile p = shading_profile_make(f * DEG, c * DEG);
            /* 0 up to the rounding of the base (~1e-16) raised to gamma >= 1/2 */
            assert_true(fabs(shading_intensity(&p, c * DEG)) < 1e-7);
            /* the base of the power is positive before c (I may underflow for large gamma) */
            double u = c * DEG - 1e-3;
            assert_true(p.beta + (1 - p.beta) * cos(u) > 0);
            assert_true(shading_intensity(&p, c * DEG / 2) > 0);
            assert_true(fabs(shading_intensity(&p, 0) - 1) < 1e-12);
        }
}

/* I''(f) = 0: the second difference changes sign across f. */
static void test_inflection_at_falloff(void **state)
{
    (void)state;
    for (double c = 40; c < 180; c += 20)
        for (double f = 20; f < c - 5; f += 15) {
            shading_profile p = shading_profile_make(f * DEG, c * DEG);
            double h = 1e-3;
            double u = f * DEG;
            double d2 = (shading_intensity(&p, u + h) - 2 * shading_intensity(&p, u) + shading_intensity(&p, u - h)) / (h * h);
            /* Relative to the profile's curvature scale, |I''(f)| is tiny. */
            double scale = fabs((shading_intensity(&p, u + 0.1) - 2 * shading_intensity(&p, u) +
                                 shading_intensity(&p, u - 0.1)) / 0.01) + 1;
            assert_true(fabs(d2) < 1e-3 * scale);
            double before = (shading_intensity(&p, u - 0.05 + h) - 2 * shading_intensity(&p, u - 0.05) +
                             shading_intensity(&p, u - 0.05 - h));
            double after = (shading_intensity(&p, u + 0.05 + h) - 2 * shading_intensity(&p, u + 0.05) +
                            shading_intensity(&p, u + 0.05 - h));
            assert_true(before * after <= 0);
        }
}

static void test_classic_cases(void **state)
{
    (void)state;
    /* Phong diffuse: f = c = pi/2 gives beta 0, gamma 1, I = cos u. */
    shading_profile d = shading_profile_make(M_PI / 2, M_PI / 2);
    assert_true(fabs(d.beta) < 1e-12 && fabs(d.gamma - 1) < 1e-12);
    for (double u = 0; u < M_PI / 2; u += 0.1) assert_true(fabs(shading_intensity(&d, u) - cos(u)) < 1e-12);
    assert_true(shading_intensity(&d, 2.0) == 0);
    /* Half-Lambert: c = pi gives beta 1/2, I = 1/2 + cos(u)/2. */
    shading_profile hl = shading_profile_make(M_PI / 2, M_PI);
    assert_true(fabs(hl.beta - 0.5) < 1e-12 && fabs(hl.gamma - 1) < 1e-12);
    for (double u = 0; u <= M_PI; u += 0.1)
        assert_true(fabs(shading_intensity(&hl, u) - (0.5 + 0.5 * cos(u))) < 1e-12);
    /* f = c: gamma = (1 - cos^2 f) / sin^2 f = 1 for every f. */
    for (double f = 0.1; f < 3.1; f += 0.2) assert_true(fabs(shading_profile_make(f, f).gamma - 1) < 1e-12);
    /* f = c = pi: the limit along c = pi, gamma = 1/2, keeps I''(pi) = 0: I = cos(u/2). */
    shading_profile pi = shading_profile_make(M_PI, M_PI);
    assert_true(fabs(pi.gamma - 0.5) < 1e-12);
    for (double u = 0; u <= M_PI; u += 0.1) assert_true(fabs(shading_intensity(&pi, u) - cos(u / 2)) < 1e-9);
}

/* Cartoon (c = 0, tau > 0) and ambient (tau = pi) through the evaluator. */
static void test_cartoon_and_ambient(void **state)
{
    (void)state;
    double n[3] = {0, 0, 1}, v[3] = {0, 0, 1}, t[3] = {1, 0, 0};
    shading_params cartoon = {.alpha = 0, .tau = 40 * DEG, .falloff = 0, .cutoff = 0};
    double l_in[3] = {sin(39 * DEG), 0, cos(39 * DEG)}, l_out[3] = {sin(41 * DEG), 0, cos(41 * DEG)};
    assert_true(shading_eval(&cartoon, n, v, l_in, t, 0).intensity == 1);
    assert_true(shading_eval(&cartoon, n, v, l_out, t, 0).intensity == 0);
    shading_params ambient = {.alpha = 0, .tau = M_PI, .falloff = M_PI / 2, .cutoff = M_PI / 2};
    double l_back[3] = {0, 0, -1};
    shading_sample s = shading_eval(&ambient, n, v, l_back, t, 0);
    assert_true(s.u == 0 && s.intensity == 1);
}

/* The limits c -> 0 and f -> 0 are step profiles, never NaN or Inf; a dense grid over
 * the whole domain is finite and in [0, 1]. */
static void test_limits_and_dense_grid(void **state)
{
    (void)state;
    shading_profile z = shading_profile_make(0, 0);
    assert_true(z.step);
    assert_true(shading_intensity(&z, 0) == 1 && shading_intensity(&z, 1e-9) == 0);
    shading_profile f0 = shading_profile_make(0, M_PI / 3);
    assert_true(f0.step);
    for (int i = 0; i <= 400; i++)
        for (int j = i; j <= 400; j++) {
            double f = i * M_PI / 400, c = j * M_PI / 400;
            shading_profile p = shading_profile_make(f, c);
            assert_true(isfinite(p.beta) && isfinite(p.gamma));
            for (int k = 0; k <= 16; k++) {
                double I = shading_intensity(&p, k * M_PI / 16);
                assert_true(isfinite(I) && I >= 0 && I <= 1);
            }
        }
    /* Tiny but non-zero values stay finite too. */
    shading_profile tiny = shading_profile_make(1e-5, 2e-5);
    assert_true(isfinite(tiny.beta) && isfinite(tiny.gamma));
}

/* alpha = 0: d = n, u = acos(n.l) - tau; alpha = 1: d = r (a Phong lobe around r). */
static void test_eval_specularity(void **state)
{
    (void)state;
    double n[3] = {0, 0, 1}, v[3] = {sin(0.3), 0, cos(0.3)}, t[3] = {1, 0, 0};
    double l[3] = {-sin(0.3), 0, cos(0.3)}; /* the mirror direction of v */
    shading_params spec = {.alpha = 1, .tau = 0, .falloff = 0.2, .cutoff = 0.4};
    assert_true(fabs(shading_eval(&spec, n, v, l, t, 0).u) < 1e-9);
    shading_params diff = {.alpha = 0, .tau = 0.1, .falloff = M_PI / 2, .cutoff = M_PI / 2};
    assert_true(fabs(shading_eval(&diff, n, v, l, t, 0).u - (0.3 - 0.1)) < 1e-9);
}

/* Anisotropy: no effect at lambda = 0, none at alpha = 0, an effect at alpha = 1, and
 * h~ reduces to h (so v~ = v) when s = 1. */
static void test_eval_anisotropy(void **state)
{
    (void)state;
    double n[3] = {0.2, 0.1, 1}, v[3] = {0.3, -0.2, 1}, l[3] = {-0.5, 0.6, 0.8}, t[3];
    shading_meridian_tangent((double[3]){0.2 / 1.0247, 0.1 / 1.0247, 1 / 1.0247}, t);
    shading_params p0 = {.alpha = 1, .falloff = 0.5, .cutoff = 1.0};
    shading_params p1 = p0;
    p1.lambda = 0.7;
    double u0 = shading_eval(&p0, n, v, l, t, 0).u, u1 = shading_eval(&p1, n, v, l, t, 0).u;
    assert_true(fabs(u0 - u1) > 1e-3);
    shading_params q0 = {.alpha = 0, .falloff = 0.5, .cutoff = 1.0}, q1 = q0;
    q1.lambda = 0.7;
    assert_true(fabs(shading_eval(&q0, n, v, l, t, 0).u - shading_eval(&q1, n, v, l, t, 0).u) < 1e-12);
}

/* Enhancement: tau~ = tau + mu tanh(kappa chi). */
static void test_eval_enhancement(void **state)
{
    (void)state;
    double n[3] = {0, 0, 1}, v[3] = {0, 0, 1}, t[3] = {1, 0, 0}, l[3] = {sin(1.0), 0, cos(1.0)};
    shading_params p = {.alpha = 0, .tau = 0.1, .falloff = M_PI / 2, .cutoff = M_PI / 2, .mu = 0.3, .chi = 30};
    double kappa = 0.02;
    double expect = 1.0 - (0.1 + 0.3 * tanh(kappa * 30));
    assert_true(fabs(shading_eval(&p, n, v, l, t, kappa).u - expect) < 1e-9);
    assert_true(fabs(shading_eval(&p, n, v, l, t, -kappa).u - (1.0 - (0.1 - 0.3 * tanh(kappa * 30)))) < 1e-9);
}

static void test_meridian_and_ramp(void **state)
{
    (void)state;
    double n[3] = {0.6, 0, 0.8}, t[3];
    shading_meridian_tangent(n, t);
    assert_true(fabs(t[0] * n[0] + t[1] * n[1] + t[2] * n[2]) < 1e-12);
    assert_true(fabs(t[1] - 1) < 1e-12); /* on the equator the meridian is +Y */
    double pole[3] = {0, 1, 0};
    shading_meridian_tangent(pole, t);
    assert_true(fabs(t[0] - 1) < 1e-12);
    float at[3] = {0, 0.5, 1}, rgba[12] = {0, 0, 0, 1, 1, 0, 0, 1, 1, 1, 1, 1};
    double c[4];
    shading_ramp_sample(at, rgba, 3, 0.25, c);
    assert_true(fabs(c[0] - 0.5) < 1e-6 && c[1] == 0);
    shading_ramp_sample(at, rgba, 3, 0.75, c);
    assert_true(fabs(c[0] - 1) < 1e-6 && fabs(c[1] - 0.5) < 1e-6);
    shading_ramp_sample(at, rgba, 1, 0.9, c);
    assert_true(c[0] == 0 && c[3] == 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_beta_gamma_closed_forms), cmocka_unit_test(test_intensity_vanishes_at_cutoff),
        cmocka_unit_test(test_inflection_at_falloff),   cmocka_unit_test(test_classic_cases),
        cmocka_unit_test(test_cartoon_and_ambient),     cmocka_unit_test(test_limits_and_dense_grid),
        cmocka_unit_test(test_eval_specularity),        cmocka_unit_test(test_eval_anisotropy),
        cmocka_unit_test(test_eval_enhancement),        cmocka_unit_test(test_meridian_and_ramp),
    };
    return cmocka_run_group_tests_name("shading", tests, NULL, NULL);
}
