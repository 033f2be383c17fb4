/* The fixed-point numeric functions (armpose/fixed/fixed_math.h) and the covariance
 * representation (fixed_cov.h), each against double over its whole input range: exhaustive
 * where the domain is small, dense sweeps plus random points otherwise. Every test prints
 * its measured worst error next to the bound it asserts; README.md in firmware/fixed/
 * tabulates them. The bounds sit a little above the measured worst cases (about 1.5x,
 * rounded), so a regression of a fraction of a bit fails.
 *
 * The long covariance run is 60 simulated seconds here (a few seconds under the
 * sanitizers); ARMPOSE_FIXED_LONG_RUN=1 in the environment runs a 10 minute session
 * (600,000 steps) with the same checks. */
#include "test_support.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "armpose/ekf.h"
#include "armpose/fixed/fixed_cov.h"
#include "armpose/fixed/fixed_math.h"
#include "reference_filter.h"

#define PI 3.14159265358979323846
#define Q30 1073741824.0
#define LSB30 (1.0 / Q30)
#define LSB29 (2.0 / Q30)

static int64_t random_bits(test_rng_t *rng)
{
    uint64_t hi = (uint64_t)(test_uniform(rng, 0.0f, 1.0f) * 4294967296.0f);
    uint64_t lo = (uint64_t)(test_uniform(rng, 0.0f, 1.0f) * 4294967296.0f);
    return (int64_t)((hi << 32) ^ lo);
}

static double uniform_d(test_rng_t *rng, double lo, double hi)
{
    /* Two float draws: 48 random bits, enough to land between any two Q1.30 values. */
    double a = (double)test_uniform(rng, 0.0f, 1.0f);
    double b = (double)test_uniform(rng, 0.0f, 1.0f);
    return lo + (hi - lo) * (a + b / 16777216.0);
}

static void report(const char *what, double worst, double bound, const char *unit)
{
    print_message("%-34s max error %.3g %s (bound %.3g)\n", what, worst, unit, bound);
    assert_true(worst <= bound);
}

static void test_isqrt_exact(void **state)
{
    (void)state;
    /* Exhaustive to 2^22, then random over all of uint64. */
    for (uint64_t x = 0; x <= ((uint64_t)1 << 22); x++) {
        uint64_t r = fx_isqrt64(x);
        assert_true(r * r <= x && (r + 1) * (r + 1) > x);
    }
    test_rng_t rng = test_rng_seeded(10);
    for (int i = 0; i < 300000; i++) {
        uint64_t x = (uint64_t)random_bits(&rng) >> (i % 64);
        uint64_t r = fx_isqrt64(x);
        assert_true(r * r <= x);
        if (r < UINT32_MAX) {
            assert_true((r + 1) * (r + 1) > x);
        }
        /* Round: |r' - sqrt(x)| <= 1/2 exactly means r'^2 - r' < x <= r'^2 + r'. */
        uint64_t rr = fx_sqrt_round64(x);
        if (rr < UINT32_MAX) {
            assert_true(rr * rr + rr >= x);
            assert_true(rr == 0 || rr * rr - rr < x);
        }
    }
    assert_int_equal(fx_isqrt64(UINT64_MAX), UINT32_MAX);
    assert_int_equal(fx_sqrt_round64(UINT64_MAX), UINT32_MAX);
}

/* sqrt in each Q format the pipeline takes roots in: half an LSB, the rounding alone. */
static void test_sqrt_q_formats(void **state)
{
    (void)state;
    const int fracs[] = {FX_UNIT_FRAC, FX_LENGTH_FRAC, FX_RATE_FRAC, FX_ACCEL_FRAC};
    test_rng_t rng = test_rng_seeded(11);
    double worst = 0.0;
    for (size_t f = 0; f < sizeof fracs / sizeof fracs[0]; f++) {
        for (int i = 0; i < 400000; i++) {
            /* A sweep over the whole positive range plus random points. */
            int32_t x = i < 200000 ? (int32_t)((int64_t)i * 10737 + 1)
                                   : (int32_t)((uint64_t)random_bits(&rng) >> 33);
            double exact = sqrt(ldexp((double)x, fracs[f]));
            double r = (double)fx_sqrt(x, fracs[f]);
            if (exact < 2147483647.0) {
                worst = fmax(worst, fabs(r - exact));
            } else {
                assert_int_equal(fx_sqrt(x, fracs[f]), INT32_MAX);
            }
        }
    }
    assert_int_equal(fx_sqrt(-5, 30), 0);
    assert_int_equal(fx_sqrt(INT32_MAX, 31), INT32_MAX); /* saturates: sqrt(2^31 * 2^31) */
    report("sqrt (Q1.30, Q4.27, Q5.26, Q8.23)", worst, 0.5, "LSB");
}

static void test_rsqrt_relative(void **state)
{
    (void)state;
    double worst = 0.0;
    test_rng_t rng = test_rng_seeded(12);
    /* Every 251st mantissa of [2^29, 2^30) at both exponent parities, then random
     * exponents over the range a variance can take. */
    for (int32_t m = 1 << 29; m < (1 << 30); m += 251) {
        for (int e = -31; e <= -30; e++) {
            fx_scaled_t x = {m, e};
            double exact = 1.0 / sqrt(ldexp((double)m, e));
            worst = fmax(worst, fabs(fx_scaled_to_double(fx_rsqrt(x)) - exact) / exact);
        }
    }
    for (int i = 0; i < 200000; i++) {
        fx_scaled_t x = {(1 << 29) + (int32_t)((uint64_t)random_bits(&rng) >> 35),
                         (int32_t)((uint64_t)random_bits(&rng) % 200) - 130};
        double exact = 1.0 / sqrt(fx_scaled_to_double(x));
        worst = fmax(worst, fabs(fx_scaled_to_double(fx_rsqrt(x)) - exact) / exact);
    }
    assert_int_equal(fx_rsqrt((fx_scaled_t){0, FX_SCALED_ZERO_EXP}).m, 0);
    assert_int_equal(fx_rsqrt((fx_scaled_t){-(1 << 29), 0}).m, 0);
    report("rsqrt (relative)", worst, 2.5e-9, "");
}

/* atan2 over the whole plane: a dense sweep of directions at radii from a few LSB to the
 * int32 limit, both signs of zero crossings, the cut at pi. The reference is atan2 of the
 * very integers passed in. */
static void test_atan2(void **state)
{
    (void)state;
    double worst = 0.0;
    const double radii[] = {3.0, 1000.0, 65536.0, 1e7, 1.0737e9, 2.1474e9};
    for (size_t r = 0; r < sizeof radii / sizeof radii[0]; r++) {
        for (int i = 0; i < 100000; i++) {
            double a = -PI + 2.0 * PI * (i + 0.5) / 100000.0;
            int32_t y = (int32_t)lround(radii[r] * sin(a));
            int32_t x = (int32_t)lround(radii[r] * cos(a));
            double exact = atan2((double)y, (double)x);
            double got = fx_to_double(fx_atan2(y, x), FX_ANGLE_FRAC);
            double d = fabs(got - exact);
            d = fmin(d, fabs(d - 2.0 * PI)); /* across the cut */
            /* Inputs of a few LSB have few distinct directions: the error is relative to the
             * representable input, so count only the well-scaled ones towards the bound. */
            if (radii[r] >= 1000.0) {
                worst = fmax(worst, d);
            } else {
                assert_true(d < 1e-6);
            }
        }
    }
    test_rng_t rng = test_rng_seeded(13);
    for (int i = 0; i < 300000; i++) {
        int32_t y = (int32_t)(random_bits(&rng) >> 32), x = (int32_t)(random_bits(&rng) >> 32);
        double exact = atan2((double)y, (double)x);
        double got = fx_to_double(fx_atan2(y, x), FX_ANGLE_FRAC);
        double d = fabs(got - exact);
        worst = fmax(worst, fmin(d, fabs(d - 2.0 * PI)));
    }
    assert_int_equal(fx_atan2(0, 0), 0);
    assert_int_equal(fx_atan2(0, -5), fx_from_double(PI, FX_ANGLE_FRAC));
    assert_int_equal(fx_atan2(7, 0), fx_from_double(PI / 2, FX_ANGLE_FRAC));
    assert_int_equal(fx_atan2(INT32_MIN, INT32_MIN), fx_atan2(-1, -1));
    /* (-pi, pi]: never -pi. */
    assert_true(fx_atan2(-1, INT32_MIN) > -fx_from_double(PI, FX_ANGLE_FRAC));
    report("atan2", worst, 2e-8, "rad");
}

/* asin over every 1024th Q1.30 input of [-1, 1] and all inputs within 2^16 LSB of +-1, where
 * it is steepest. The reference is asin of the exact input. */
static void test_asin(void **state)
{
    (void)state;
    double worst = 0.0;
    for (int64_t s = -(1 << 30); s <= (1 << 30); s += 1024) {
        double exact = asin((double)s * LSB30);
        worst = fmax(worst, fabs(fx_to_double(fx_asin((int32_t)s), FX_ANGLE_FRAC) - exact));
    }
    for (int64_t d = 0; d <= 65536; d++) {
        for (int sign = -1; sign <= 1; sign += 2) {
            int32_t s = (int32_t)(sign * ((1 << 30) - d));
            double exact = asin((double)s * LSB30);
            worst = fmax(worst, fabs(fx_to_double(fx_asin(s), FX_ANGLE_FRAC) - exact));
        }
    }
    /* Beyond +-1 it clamps (arm_elbow_sine clips before it, this is the guard). */
    assert_int_equal(fx_asin(INT32_MAX), fx_asin(1 << 30));
    assert_int_equal(fx_asin(INT32_MIN), fx_asin(-(1 << 30)));
    report("asin", worst, 1.2e-8, "rad");
}

static void test_sincos(void **state)
{
    (void)state;
    double worst = 0.0, worst_norm = 0.0;
    /* Every 4093rd angle of the whole Q2.29 range [-4, 4) (about a million). */
    for (int64_t a = INT32_MIN; a <= INT32_MAX; a += 4093) {
        fx_unit_t s, c;
        fx_sincos((int32_t)a, &s, &c);
        double x = (double)a * LSB29;
        worst = fmax(worst, fmax(fabs(s * LSB30 - sin(x)), fabs(c * LSB30 - cos(x))));
        if (((a - INT32_MIN) / 4093) % 64 == 0) {
            double n = hypot(s * LSB30, c * LSB30);
            worst_norm = fmax(worst_norm, fabs(n - 1.0));
        }
    }
    report("sin, cos", worst, 1.3e-8, "");
    report("|(sin, cos)| - 1", worst_norm, 1.3e-8, "");
}

static void test_exp_neg(void **state)
{
    (void)state;
    double worst = 0.0;
    /* Every 2003rd Q5.26 input of [0, 32), and all of [0, 2^16) (dt/tau at 1 kHz is
     * 0.002, 2^17 LSB): the rate model's decay and the sensor filter's. */
    for (int32_t x = 0; x < INT32_MAX - 2003; x += x < 65536 ? 1 : 2003) {
        double exact = exp(-(double)x / 67108864.0);
        worst = fmax(worst, fabs(fx_exp_neg(x) * LSB30 - exact));
    }
    assert_int_equal(fx_exp_neg(0), 1 << 30);
    assert_int_equal(fx_exp_neg(-100), 1 << 30);
    assert_int_equal(fx_exp_neg(INT32_MAX), 0);
    report("exp(-x)", worst, 3e-9, "");
}

static fx_quat_t to_fx_quat(quat_d q)
{
    return (fx_quat_t){fx_from_double(q.w, 30), fx_from_double(q.x, 30), fx_from_double(q.y, 30),
                       fx_from_double(q.z, 30)};
}

static quat_d from_fx_quat(fx_quat_t q)
{
    return (quat_d){q.w * LSB30, q.x * LSB30, q.y * LSB30, q.z * LSB30};
}

static double quat_diff(quat_d a, quat_d b)
{
    return fmax(fmax(fabs(a.w - b.w), fabs(a.x - b.x)), fmax(fabs(a.y - b.y), fabs(a.z - b.z)));
}

static quat_d random_quat_d(test_rng_t *rng)
{
    quat_d q = {uniform_d(rng, -1, 1), uniform_d(rng, -1, 1), uniform_d(rng, -1, 1),
                uniform_d(rng, -1, 1)};
    double n = sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
    return (quat_d){q.w / n, q.x / n, q.y / n, q.z / n};
}

static void test_quaternion_algebra(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(14);
    double worst_mul = 0.0, worst_norm = 0.0, worst_unit = 0.0, worst_rot = 0.0, worst_rv = 0.0;
    double worst_near = 0.0;
    for (int i = 0; i < 200000; i++) {
        fx_quat_t p = to_fx_quat(random_quat_d(&rng)), q = to_fx_quat(random_quat_d(&rng));
        quat_d pd = from_fx_quat(p), qd = from_fx_quat(q);
        worst_mul = fmax(worst_mul,
                         quat_diff(from_fx_quat(fx_quat_multiply(p, q)), quat_d_multiply(pd, qd)));

        /* Normalisation of anything from 1e-4 to 1.9 in norm (a drifted or a raw sum). */
        double scale = exp(uniform_d(&rng, log(1e-4), log(1.9)));
        quat_d raw = random_quat_d(&rng);
        fx_quat_t r = {fx_from_double(raw.w * scale, 30), fx_from_double(raw.x * scale, 30),
                       fx_from_double(raw.y * scale, 30), fx_from_double(raw.z * scale, 30)};
        quat_d rd = from_fx_quat(r);
        double n = sqrt(rd.w * rd.w + rd.x * rd.x + rd.y * rd.y + rd.z * rd.z);
        quat_d expected = {rd.w / n, rd.x / n, rd.y / n, rd.z / n};
        quat_d got = from_fx_quat(fx_quat_normalise(r));
        worst_norm = fmax(worst_norm, quat_diff(got, expected));
        worst_unit =
            fmax(worst_unit,
                 fabs(sqrt(got.w * got.w + got.x * got.x + got.y * got.y + got.z * got.z) - 1.0));
        /* Near unit, the series path (| |q|^2 - 1 | < 2^-10, what the filter renormalises):
         * norms from 1 - 2^-11.5 to 1 + 2^-11.5, in LSB of Q1.30. */
        double near_scale = 1.0 + uniform_d(&rng, -3.4e-4, 3.4e-4);
        fx_quat_t nq = {
            fx_from_double(raw.w * near_scale, 30), fx_from_double(raw.x * near_scale, 30),
            fx_from_double(raw.y * near_scale, 30), fx_from_double(raw.z * near_scale, 30)};
        quat_d nd = from_fx_quat(nq);
        double nn = sqrt(nd.w * nd.w + nd.x * nd.x + nd.y * nd.y + nd.z * nd.z);
        worst_near =
            fmax(worst_near, quat_diff(from_fx_quat(fx_quat_normalise(nq)),
                                       (quat_d){nd.w / nn, nd.x / nn, nd.y / nn, nd.z / nn}) *
                                 Q30);

        /* Rotation of a length vector (Q4.27, up to 8 m per axis), against R(q) in double. */
        double v[3] = {uniform_d(&rng, -8, 8), uniform_d(&rng, -8, 8), uniform_d(&rng, -8, 8)};
        fx_vec3_t fv = {fx_from_double(v[0], 27), fx_from_double(v[1], 27),
                        fx_from_double(v[2], 27)};
        double vd[3] = {fv.x / 134217728.0, fv.y / 134217728.0, fv.z / 134217728.0};
        quat_d vq = {0.0, vd[0], vd[1], vd[2]};
        quat_d rot = quat_d_multiply(quat_d_multiply(qd, vq), (quat_d){qd.w, -qd.x, -qd.y, -qd.z});
        fx_vec3_t out = fx_quat_rotate(q, fv);
        double e = fmax(fmax(fabs(out.x / 134217728.0 - rot.x), fabs(out.y / 134217728.0 - rot.y)),
                        fabs(out.z / 134217728.0 - rot.z));
        /* In LSB of the length format; q is unit to its own rounding, which the double
         * product q v q* carries too. */
        worst_rot = fmax(worst_rot, e * 134217728.0);
        fx_vec3_t back = fx_quat_rotate_inverse(q, out);
        assert_true(labs((long)(back.x - fv.x)) < 64 && labs((long)(back.y - fv.y)) < 64 &&
                    labs((long)(back.z - fv.z)) < 64);

        /* Rotation vectors: small (the 1 kHz step, series branch) and up to 3.4 rad. */
        double mag = i % 2 == 0 ? uniform_d(&rng, 0, 0.05) : uniform_d(&rng, 0, 3.4);
        double axis[3] = {uniform_d(&rng, -1, 1), uniform_d(&rng, -1, 1), uniform_d(&rng, -1, 1)};
        double an = sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]);
        fx_vec3_t rv = {fx_from_double(axis[0] / an * mag, 29),
                        fx_from_double(axis[1] / an * mag, 29),
                        fx_from_double(axis[2] / an * mag, 29)};
        double rvd[3] = {rv.x * LSB29, rv.y * LSB29, rv.z * LSB29};
        double angle = sqrt(rvd[0] * rvd[0] + rvd[1] * rvd[1] + rvd[2] * rvd[2]);
        double sc = angle > 0 ? sin(0.5 * angle) / angle : 0.5;
        quat_d expected_rv = {cos(0.5 * angle), rvd[0] * sc, rvd[1] * sc, rvd[2] * sc};
        worst_rv =
            fmax(worst_rv, quat_diff(from_fx_quat(fx_quat_from_rotation_vector(rv)), expected_rv));
    }
    fx_quat_t zero = {0, 0, 0, 0};
    assert_int_equal(fx_quat_normalise(zero).w, 1 << 30);
    /* Saturated inputs do not overflow (components near +-2). */
    fx_quat_t big = {INT32_MIN, INT32_MIN, INT32_MAX, INT32_MAX};
    quat_d bn = from_fx_quat(fx_quat_normalise(big));
    assert_true(fabs(bn.w + 0.5) < 1e-8 && fabs(bn.z - 0.5) < 1e-8);
    (void)fx_quat_multiply(big, big);
    assert_true(fx_quat_dot(big, big) > 0);
    report("quat multiply (per component)", worst_mul, 2.5e-9, "");
    report("quat normalise (per component)", worst_norm, 4e-9, "");
    report("quat normalise: | |q| - 1 |", worst_unit, 4e-9, "");
    report("quat normalise near unit (series)", worst_near, 0.75, "LSB");
    report("quat rotate (Q4.27 LSB, |v| <= 14 m)", worst_rot, 6.0, "LSB");
    report("quat from rotation vector", worst_rv, 1e-8, "");
}

/* Cholesky and solve on random SPD matrices over the information's and the covariance's
 * magnitudes (1e-12 to 1e8) and condition numbers to 1e7 (a damped Gauss-Newton system is
 * below 3e6). Error of x relative to |x|, divided by the condition number: the measure a
 * backward-stable solve bounds by a constant times the working precision. */
static void test_cholesky_solve(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(15);
    double worst = 0.0, worst_l = 0.0;
    for (int trial = 0; trial < 30000; trial++) {
        int n = 3 + trial % 2;
        double cond = exp(uniform_d(&rng, 0.0, log(1e7)));
        double mag = exp(uniform_d(&rng, log(1e-12), log(1e8)));
        /* A = Q diag(lambda) Q^T from a random orthogonal Q (Gram-Schmidt). */
        double qm[4][4], lam[4], a[4][4];
        for (int i = 0; i < n; i++) {
            for (int j = 0; j < n; j++) {
                qm[i][j] = uniform_d(&rng, -1, 1);
            }
            for (int k = 0; k < i; k++) {
                double d = 0;
                for (int j = 0; j < n; j++) {
                    d += qm[i][j] * qm[k][j];
                }
                for (int j = 0; j < n; j++) {
                    qm[i][j] -= d * qm[k][j];
                }
            }
            double nn = 0;
            for (int j = 0; j < n; j++) {
                nn += qm[i][j] * qm[i][j];
            }
            for (int j = 0; j < n; j++) {
                qm[i][j] /= sqrt(nn);
            }
            lam[i] = mag * pow(cond, -(double)i / (n - 1));
        }
        /* Block-floating input, as a caller builds it: one exponent for the matrix. */
        int e;
        (void)frexp(mag, &e);
        int a_exp = e - 31;
        int32_t ai[FX_SOLVE_MAX][FX_SOLVE_MAX] = {{0}};
        double ad[4][4];
        for (int i = 0; i < n; i++) {
            for (int j = 0; j < n; j++) {
                a[i][j] = 0;
                for (int k = 0; k < n; k++) {
                    a[i][j] += qm[k][i] * lam[k] * qm[k][j];
                }
            }
        }
        for (int i = 0; i < n; i++) {
            for (int j = 0; j < n; j++) {
                ai[i][j] = fx_from_double(ldexp(0.5 * (a[i][j] + a[j][i]), -a_exp), 0);
                ad[i][j] = ldexp((double)ai[i][j], a_exp); /* what the solver really gets */
            }
        }
        int32_t l[FX_SOLVE_MAX][FX_SOLVE_MAX];
        fx_scaled_t inv[FX_SOLVE_MAX];
        int l_exp;
        assert_true(fx_cholesky(n, (const int32_t(*)[FX_SOLVE_MAX])ai, a_exp, l, inv, &l_exp));
        /* L L^T against A, relative to the largest entry. */
        double amax = 0, lerr = 0;
        for (int i = 0; i < n; i++) {
            for (int j = 0; j < n; j++) {
                double s = 0;
                for (int k = 0; k < n; k++) {
                    s += ldexp((double)l[i][k], l_exp - 30) * ldexp((double)l[j][k], l_exp - 30);
                }
                amax = fmax(amax, fabs(ad[i][j]));
                lerr = fmax(lerr, fabs(s - ad[i][j]));
            }
        }
        worst_l = fmax(worst_l, lerr / amax);
        double b[4], xd[4];
        fx_scaled_t bs[FX_SOLVE_MAX], xs[FX_SOLVE_MAX];
        for (int i = 0; i < n; i++) {
            b[i] = uniform_d(&rng, -1, 1) * exp(uniform_d(&rng, -20, 20));
            bs[i] = fx_scaled_from_double(b[i]);
            b[i] = fx_scaled_to_double(bs[i]);
        }
        /* Double reference: Gaussian elimination with partial pivoting. */
        double m[4][5];
        for (int i = 0; i < n; i++) {
            for (int j = 0; j < n; j++) {
                m[i][j] = ad[i][j];
            }
            m[i][n] = b[i];
        }
        for (int c = 0; c < n; c++) {
            int p = c;
            for (int r = c + 1; r < n; r++) {
                if (fabs(m[r][c]) > fabs(m[p][c])) {
                    p = r;
                }
            }
            for (int j = 0; j <= n; j++) {
                double t = m[c][j];
                m[c][j] = m[p][j];
                m[p][j] = t;
            }
            for (int r = c + 1; r < n; r++) {
                double f = m[r][c] / m[c][c];
                for (int j = c; j <= n; j++) {
                    m[r][j] -= f * m[c][j];
                }
            }
        }
        for (int i = n - 1; i >= 0; i--) {
            double s = m[i][n];
            for (int j = i + 1; j < n; j++) {
                s -= m[i][j] * xd[j];
            }
            xd[i] = s / m[i][i];
        }
        fx_cholesky_solve(n, (const int32_t(*)[FX_SOLVE_MAX])l, inv, l_exp, bs, xs);
        double xn = 0, err = 0;
        for (int i = 0; i < n; i++) {
            xn = fmax(xn, fabs(xd[i]));
            err = fmax(err, fabs(fx_scaled_to_double(xs[i]) - xd[i]));
        }
        worst = fmax(worst, err / xn / cond);
    }
    /* Not positive definite: refused. */
    int32_t bad[FX_SOLVE_MAX][FX_SOLVE_MAX] = {{1 << 20, 2 << 20}, {2 << 20, 1 << 20}};
    int32_t l[FX_SOLVE_MAX][FX_SOLVE_MAX];
    fx_scaled_t inv[FX_SOLVE_MAX];
    int l_exp;
    assert_false(fx_cholesky(2, (const int32_t(*)[FX_SOLVE_MAX])bad, 0, l, inv, &l_exp));
    int32_t zero_diag[FX_SOLVE_MAX][FX_SOLVE_MAX] = {{0}};
    assert_false(fx_cholesky(3, (const int32_t(*)[FX_SOLVE_MAX])zero_diag, 0, l, inv, &l_exp));
    report("cholesky |L L^T - A| / max|A|", worst_l, 8e-9, "");
    report("cholesky solve |dx| / |x| / cond", worst, 6e-9, "");
}

/* ---- The covariance recursion over a long run --------------------------------------- */

#define N FX_COV_N
#define DT 1e-3
#define TAU 0.5
#define RATE_SIGMA 1.5
#define BIAS_WALK 1e-5
#define QUAT_WALK 1e-6
#define GYRO_VAR (7e-3 * 7e-3)

typedef struct {
    double p[N][N];
} cov_d;

static void rate_at(double t, double rate[3])
{
    rate[0] = 0.8 * sin(2 * PI * 0.31 * t);
    rate[1] = 0.5 * sin(2 * PI * 0.17 * t + 1.0);
    rate[2] = 1.2 * sin(2 * PI * 0.11 * t + 2.0);
}

static void propagate_d(cov_d *c, quat_d q, quat_d dq, double dt, double quat_var)
{
    double f[N][N], qd[N] = {0};
    for (int i = 6; i < N; i++) {
        qd[i] = quat_var;
    }
    reference_attitude_transition(q, dq, dt, f);
    reference_sandwich(f, c->p, qd, c->p);
}

/* Smallest pivot ratio of the LDL^T of the correlation matrix of p: > 0 means positive
 * definite, and its size says how far from losing it. */
static double min_pivot(double p[N][N])
{
    double a[N][N];
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++) {
            a[i][j] = p[i][j] / sqrt(p[i][i] * p[j][j]);
        }
    }
    double worst = 1.0;
    for (int j = 0; j < N; j++) {
        double d = a[j][j];
        if (!(d > 0)) {
            return d;
        }
        worst = fmin(worst, d);
        for (int i = j + 1; i < N; i++) {
            double f = a[i][j] / d;
            for (int k = j; k < N; k++) {
                a[i][k] -= f * a[j][k];
            }
        }
    }
    return worst;
}

static void run_covariance(long steps)
{
    double decay = exp(-DT / TAU);
    double rate_var = RATE_SIGMA * RATE_SIGMA * (1 - decay * decay);
    double bias_var = BIAS_WALK * BIAS_WALK * DT, quat_var = QUAT_WALK * QUAT_WALK * DT;

    fx_cov_t fx;
    fx_cov_init(&fx, fx_scaled_from_double(1.0), fx_scaled_from_double(0.03 * 0.03),
                fx_scaled_from_double(1e-4));
    fx_unit_t fx_decay = fx_exp_neg(fx_from_double(DT / TAU, 26));
    fx_scaled_t fx_rate_var = fx_scaled_from_double(rate_var);
    fx_scaled_t fx_bias_var = fx_scaled_from_double(bias_var);
    fx_scaled_t fx_quat_var = fx_scaled_from_double(quat_var);
    fx_scaled_t fx_gyro_var = fx_scaled_from_double(GYRO_VAR);
    fx_scaled_t fx_one = fx_scaled_from_double(1.0);
    fx_time_t fx_h = fx_from_double(0.5 * DT, FX_TIME_FRAC);

    static cov_d ref;
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++) {
            ref.p[i][j] = 0;
        }
        ref.p[i][i] = i < 3 ? 1.0 : i < 6 ? 0.03 * 0.03 : 1e-4;
    }
    /* The float build's own recursion (ekf.c), its state pinned to the same trajectory:
     * what "as good as the float build" is measured against. */
    ekf_t ekf;
    quat_d q = {0.8, 0.2, -0.4, 0.4};
    double qn = sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
    q = (quat_d){q.w / qn, q.x / qn, q.y / qn, q.z / qn};
    ekf_init(&ekf, (quat_t){(float)q.w, (float)q.x, (float)q.y, (float)q.z}, 1.0f, 0.03f * 0.03f,
             1e-4f);
    const ekf_process_noise_t noise = {(float)TAU, (float)RATE_SIGMA, (float)BIAS_WALK,
                                       (float)QUAT_WALK};
    const bool all_axes[3] = {true, true, true};

    double worst_fx = 0.0, worst_float = 0.0, worst_diag_fx = 0.0, worst_diag_float = 0.0;
    double min_pivot_fx = 1.0;
    int worst_at[5] = {0};
    int64_t fx_failures = 0;
    for (long step = 0; step < steps; step++) {
        double t = (double)step * DT;
        double rate[3];
        rate_at(t, rate);
        double rv[3] = {rate[0] * DT, rate[1] * DT, rate[2] * DT};
        quat_d dq = quat_d_from_rotation_vector(rv);
        fx_quat_t fq = to_fx_quat(q);
        fx_vec3_t frv = {fx_from_double(rv[0], 29), fx_from_double(rv[1], 29),
                         fx_from_double(rv[2], 29)};
        fx_quat_t fdq = fx_quat_from_rotation_vector(frv);

        /* predict_rate, three gyro rows, propagate, three attitude rows (estimator.c). */
        fx_cov_predict_rate(&fx, fx_decay, fx_rate_var, fx_bias_var);
        reference_predict_rate(NULL, ref.p, decay, rate_var, bias_var);
        for (int k = 0; k < 3; k++) {
            ekf.x[EKF_RATE + k] = (float)rate[k];
            ekf.x[EKF_BIAS + k] = 0.0f;
        }
        ekf.x[EKF_QUAT] = (float)q.w;
        ekf.x[EKF_QUAT + 1] = (float)q.x;
        ekf.x[EKF_QUAT + 2] = (float)q.y;
        ekf.x[EKF_QUAT + 3] = (float)q.z;
        ekf_predict_rate(&ekf, &noise, (float)DT);
        ekf_update_gyro(&ekf, (vec3_t){(float)rate[0], (float)rate[1], (float)rate[2]},
                        (float)GYRO_VAR, all_axes);
        fx_scaled_t dx[N];
        for (int k = 0; k < 3; k++) {
            int32_t h[N] = {0};
            h[FX_COV_RATE + k] = 1 << 30;
            h[FX_COV_BIAS + k] = 1 << 30;
            fx_failures += !fx_cov_update(&fx, h, 0, fx_gyro_var, fx_one, dx);
            double hd[N] = {0};
            hd[k] = hd[3 + k] = 1.0;
            reference_update_row(NULL, ref.p, hd, GYRO_VAR, 0.0);
        }
        /* ekf_propagate_attitude moves the float state: set it back afterwards. */
        ekf.x[EKF_RATE] = (float)rate[0];
        ekf_propagate_attitude(&ekf, (float)DT);
        fx_cov_propagate(&fx, fq, fdq, fx_h, fx_quat_var);
        propagate_d(&ref, q, dq, DT, quat_var);
        q = quat_d_multiply(q, dq);
        qn = sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
        q = (quat_d){q.w / qn, q.x / qn, q.y / qn, q.z / qn};

        /* The fit's information for this attitude: gravity seen in upper-arm axes, the
         * wrist from a slowly moving elbow. */
        double g[3] = {2 * (q.x * q.z - q.w * q.y) * 9.81, 2 * (q.y * q.z + q.w * q.x) * 9.81,
                       (1 - 2 * (q.x * q.x + q.y * q.y)) * 9.81};
        double t4 = 0.6 * sin(2 * PI * 0.05 * t);
        double w0[3] = {0.27 * cos(t4), 0.0, -0.30 - 0.27 * sin(t4)};
        double info[3][3];
        test_fit_information_d(g, w0, info);
        float info_f[3][3];
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                info_f[i][j] = (float)info[i][j];
            }
        }
        ekf.x[EKF_QUAT] = (float)q.w;
        ekf.x[EKF_QUAT + 1] = (float)q.x;
        ekf.x[EKF_QUAT + 2] = (float)q.y;
        ekf.x[EKF_QUAT + 3] = (float)q.z;
        (void)ekf_update_attitude_information(
            &ekf, (quat_t){(float)q.w, (float)q.x, (float)q.y, (float)q.z}, info_f);

        /* Fixed: the information as a block-floating matrix, its Cholesky factor C, rows
         * C^T m(q) (ekf_update_attitude_information), unit noise. */
        int32_t ai[FX_SOLVE_MAX][FX_SOLVE_MAX] = {{0}};
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                ai[i][j] = fx_from_double(info[i][j], 5); /* < 2^31 up to 6.7e7 */
            }
        }
        int32_t cl[FX_SOLVE_MAX][FX_SOLVE_MAX];
        fx_scaled_t cinv[FX_SOLVE_MAX];
        int c_exp;
        assert_true(fx_cholesky(3, (const int32_t(*)[FX_SOLVE_MAX])ai, -5, cl, cinv, &c_exp));
        fx_quat_t fq1 = to_fx_quat(q);
        const int32_t mq[3][4] = {{-fq1.x, fq1.w, fq1.z, -fq1.y},
                                  {-fq1.y, -fq1.z, fq1.w, fq1.x},
                                  {-fq1.z, fq1.y, -fq1.x, fq1.w}};
        double c_d[3][3] = {{0}};
        for (int j = 0; j < 3; j++) {
            for (int i = j; i < 3; i++) {
                double s = info[i][j];
                for (int k = 0; k < j; k++) {
                    s -= c_d[i][k] * c_d[j][k];
                }
                c_d[i][j] = i == j ? sqrt(s) : s / c_d[j][j];
            }
        }
        const double mqd[3][4] = {
            {-q.x, q.w, q.z, -q.y}, {-q.y, -q.z, q.w, q.x}, {-q.z, q.y, -q.x, q.w}};
        for (int i = 0; i < 3; i++) {
            int32_t h[N] = {0};
            double hd[N] = {0};
            for (int j = 0; j < 4; j++) {
                int64_t s = 0;
                for (int k = i; k < 3; k++) {
                    s += (int64_t)cl[k][i] * mq[k][j];
                    hd[6 + j] += c_d[k][i] * mqd[k][j];
                }
                h[6 + j] = fx_saturate(fx_round_shift(s, 30));
            }
            fx_failures += !fx_cov_update(&fx, h, c_exp, fx_one, fx_one, dx);
            reference_update_row(NULL, ref.p, hd, 1.0, 0.0);
        }

        bool check = step % 50 == 0 || step == steps - 1;
        if (!check) {
            continue;
        }
        double pf[N][N];
        for (int i = 0; i < N; i++) {
            for (int j = 0; j < N; j++) {
                assert_int_equal(fx.m[i][j], fx.m[j][i]); /* exactly symmetric */
                pf[i][j] = fx_scaled_to_double(fx_cov_get(&fx, i, j));
            }
        }
        double mp = min_pivot(pf);
        if (!(mp > 0)) {
            print_message("step %ld: fixed-point P lost positive definiteness (pivot %g)\n", step,
                          mp);
            fail();
        }
        min_pivot_fx = fmin(min_pivot_fx, mp);
        /* Skip the first second: both start from the same P0 and that transient is where
         * the float build's own error is meaningless (values jump by 1e5). */
        if (t < 1.0) {
            continue;
        }
        for (int i = 0; i < N; i++) {
            for (int j = 0; j < N; j++) {
                double scale = sqrt(ref.p[i][i] * ref.p[j][j]);
                double ef = fabs(pf[i][j] - ref.p[i][j]) / scale;
                double eg = fabs((double)ekf.p[i][j] - ref.p[i][j]) / scale;
                if (ef > worst_fx) {
                    worst_fx = ef;
                    worst_at[0] = i;
                    worst_at[1] = j;
                    worst_at[2] = (int)t;
                }
                if (eg > worst_float) {
                    worst_float = eg;
                    worst_at[3] = i;
                    worst_at[4] = j;
                }
                if (i == j) {
                    worst_diag_fx = fmax(worst_diag_fx, ef);
                    worst_diag_float = fmax(worst_diag_float, eg);
                }
            }
        }
    }
    assert_int_equal(fx_failures, 0);
    print_message("covariance, %ld steps (%.0f s at 1 kHz):\n", steps, (double)steps * DT);
    print_message("  P_ij error / sqrt(P_ii P_jj): fixed %.3g, float build %.3g\n", worst_fx,
                  worst_float);
    print_message("  worst fixed at P[%d][%d] (t = %d s), float at P[%d][%d]\n", worst_at[0],
                  worst_at[1], worst_at[2], worst_at[3], worst_at[4]);
    print_message("  diagonal relative error:      fixed %.3g, float build %.3g\n", worst_diag_fx,
                  worst_diag_float);
    print_message("  smallest LDL pivot of the correlation matrix: fixed %.3g\n", min_pivot_fx);
    print_message("  final sigmas: rate %.3g, bias %.3g, quat %.3g (double reference)\n",
                  sqrt(ref.p[0][0]), sqrt(ref.p[3][3]), sqrt(ref.p[7][7]));
    /* The fixed recursion is to stay at least as close to double as the float build. */
    assert_true(worst_fx <= fmax(worst_float, 1e-4));
    assert_true(worst_diag_fx <= fmax(worst_diag_float, 1e-4));
}

static void test_covariance_long_run(void **state)
{
    (void)state;
    const char *env = getenv("ARMPOSE_FIXED_LONG_RUN");
    run_covariance(env != NULL && env[0] == '1' ? 600000L : 60000L);
}

/* One update row against the double formulas, including the state correction, across
 * variances from 1e-12 to 10, rows scaled by 2^-10 to 2^20 and noise from 1e-5 to 1e4 of
 * the prior h P h^T. */
static void test_covariance_update_row(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(16);
    double worst_p = 0.0, worst_dx = 0.0, worst_float = 0.0;
    for (int trial = 0; trial < 3000; trial++) {
        double sig[N];
        for (int i = 0; i < N; i++) {
            sig[i] = exp(uniform_d(&rng, log(1e-6), log(3.0)));
        }
        fx_cov_t fx;
        fx_cov_init(&fx, fx_scaled_from_double(sig[0] * sig[0]),
                    fx_scaled_from_double(sig[3] * sig[3]), fx_scaled_from_double(sig[6] * sig[6]));
        /* Correlate it by a few random updates first, in fixed point. */
        fx_scaled_t dx[N];
        for (int k = 0; k < 4; k++) {
            int32_t h[N];
            for (int i = 0; i < N; i++) {
                h[i] = fx_from_double(uniform_d(&rng, -1, 1), 30);
            }
            int e = (int)uniform_d(&rng, -5, 15);
            double hph = 0.0;
            for (int i = 0; i < N; i++) {
                for (int j = 0; j < N; j++) {
                    hph += ldexp((double)h[i], e - 30) * ldexp((double)h[j], e - 30) *
                           fx_scaled_to_double(fx_cov_get(&fx, i, j));
                }
            }
            /* Noise from 1e-5 to 1e3 of the prior h P h^T: a reduction beyond 1e-5 in one
             * row is more than any of the estimator's (gyro 5e-5, attitude 3e-4). */
            double r = hph * exp(uniform_d(&rng, log(1e-5), log(1e3)));
            (void)fx_cov_update(&fx, h, e, fx_scaled_from_double(r), fx_scaled_from_double(0.0),
                                dx);
        }
        double p[N][N];
        for (int i = 0; i < N; i++) {
            for (int j = 0; j < N; j++) {
                p[i][j] = fx_scaled_to_double(fx_cov_get(&fx, i, j));
            }
        }
        int32_t h[N];
        double hd[N];
        int h_exp = (int)uniform_d(&rng, -10, 20);
        for (int i = 0; i < N; i++) {
            h[i] = i % 3 == 0 ? 0 : fx_from_double(uniform_d(&rng, -1, 1), 30);
            hd[i] = ldexp((double)h[i], h_exp - 30);
        }
        double hph = 0.0;
        for (int i = 0; i < N; i++) {
            for (int j = 0; j < N; j++) {
                hph += hd[i] * hd[j] * p[i][j];
            }
        }
        double r = hph * exp(uniform_d(&rng, log(1e-5), log(1e4)));
        double innovation = uniform_d(&rng, -1, 1);
        fx_scaled_t rs = fx_scaled_from_double(r), is = fx_scaled_from_double(innovation);
        r = fx_scaled_to_double(rs);
        innovation = fx_scaled_to_double(is);
        assert_true(fx_cov_update(&fx, h, h_exp, rs, is, dx));
        double u[N], s = r;
        for (int i = 0; i < N; i++) {
            u[i] = 0;
            for (int k = 0; k < N; k++) {
                u[i] += p[i][k] * hd[k];
            }
        }
        for (int k = 0; k < N; k++) {
            s += hd[k] * u[k];
        }
        /* The same row in float, as ekf.c would do it, for scale. */
        float pf[N][N], uf[N], sf = (float)r;
        for (int i = 0; i < N; i++) {
            for (int j = 0; j < N; j++) {
                pf[i][j] = (float)p[i][j];
            }
        }
        for (int i = 0; i < N; i++) {
            uf[i] = 0.0f;
            for (int k = 0; k < N; k++) {
                uf[i] += pf[i][k] * (float)hd[k];
            }
        }
        for (int k = 0; k < N; k++) {
            sf += (float)hd[k] * uf[k];
        }
        for (int i = 0; i < N; i++) {
            for (int j = 0; j < N; j++) {
                double expected = p[i][j] - u[i] * u[j] / s;
                double got = (double)(pf[i][j] - uf[i] * uf[j] / sf);
                worst_float = fmax(worst_float, fabs(got - expected) / sqrt(p[i][i] * p[j][j]));
            }
        }
        for (int i = 0; i < N; i++) {
            double e = fabs(fx_scaled_to_double(dx[i]) - u[i] * innovation / s);
            worst_dx = fmax(worst_dx, e / (sqrt(p[i][i]) * fabs(innovation) / sqrt(s) + 1e-300));
            for (int j = 0; j < N; j++) {
                double expected = p[i][j] - u[i] * u[j] / s;
                double got = fx_scaled_to_double(fx_cov_get(&fx, i, j));
                worst_p = fmax(worst_p, fabs(got - expected) / sqrt(p[i][i] * p[j][j]));
            }
        }
    }
    int32_t zero[N] = {0};
    fx_scaled_t dx[N];
    fx_cov_t fx;
    fx_cov_init(&fx, fx_scaled_from_double(1.0), fx_scaled_from_double(1.0),
                fx_scaled_from_double(1.0));
    assert_false(
        fx_cov_update(&fx, zero, 0, fx_scaled_from_double(1.0), fx_scaled_from_double(1.0), dx));
    print_message("cov row update: the same row in float: %.3g\n", worst_float);
    /* Rows along a near-singular direction of a strongly correlated P cancel in h P h^T:
     * both builds lose digits there, the fixed one 2^6 fewer (30 bits against 24). */
    report("cov row update: P (rel. to sigma_i sigma_j)", worst_p, 7e-7, "");
    assert_true(worst_p * 8.0 < worst_float);
    report("cov row update: dx (rel. to its scale)", worst_dx, 3e-7, "");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_isqrt_exact),
        cmocka_unit_test(test_sqrt_q_formats),
        cmocka_unit_test(test_rsqrt_relative),
        cmocka_unit_test(test_atan2),
        cmocka_unit_test(test_asin),
        cmocka_unit_test(test_sincos),
        cmocka_unit_test(test_exp_neg),
        cmocka_unit_test(test_quaternion_algebra),
        cmocka_unit_test(test_cholesky_solve),
        cmocka_unit_test(test_covariance_update_row),
        cmocka_unit_test(test_covariance_long_run),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
