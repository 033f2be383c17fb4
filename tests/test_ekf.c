/* Kalman filter of section 2.6 over x = [Omega, b, Q] (docs/method.md, tuning from
 * section 4).
 *
 * Reference computations are in double from the float inputs. Tolerances: float32 epsilon
 * 1.2e-7; covariance entries O(1) formed by sums of ~10 products carry ~10 ulp (1e-6). */
#include "test_support.h"

#include <math.h>
#include <string.h>

#include "armpose/ekf.h"
#include "reference_filter.h"

#define N EKF_STATE_SIZE
#define DT 1e-3f

/* docs/method.md. */
static const ekf_process_noise_t TUNING = {0.5f, 1.5f, 1e-5f, 1e-6f};
#define GYRO_VAR (7e-3f * 7e-3f)
#define ATTITUDE_VAR (1e-3f * 1e-3f)

/* The prediction of one sample without the gyro update in between (ekf.h: rate half, then
 * attitude half). */
static void predict(ekf_t *ekf, const ekf_process_noise_t *noise, float dt)
{
    ekf_predict_rate(ekf, noise, dt);
    ekf_propagate_attitude(ekf, dt);
}

static void random_state(test_rng_t *rng, ekf_t *ekf)
{
    vec3_t rate = test_random_vec3(rng, -2.0f, 2.0f);
    vec3_t bias = test_random_vec3(rng, -0.05f, 0.05f);
    ekf_init(ekf, test_random_quat(rng), 1.0f, 1e-3f, 1e-4f);
    ekf->x[EKF_RATE + 0] = rate.x;
    ekf->x[EKF_RATE + 1] = rate.y;
    ekf->x[EKF_RATE + 2] = rate.z;
    ekf->x[EKF_BIAS + 0] = bias.x;
    ekf->x[EKF_BIAS + 1] = bias.y;
    ekf->x[EKF_BIAS + 2] = bias.z;
}

/* P = A A^T / N + 0.1 I with A uniform in [-1, 1]: SPD, entries O(1), well conditioned. */
static void random_spd(test_rng_t *rng, float p[N][EKF_ROW_STRIDE])
{
    float a[N][N];
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++) {
            a[i][j] = test_uniform(rng, -1.0f, 1.0f);
        }
    }
    for (int i = 0; i < N; i++) {
        for (int j = 0; j <= i; j++) {
            double s = 0.0;
            for (int k = 0; k < N; k++) {
                s += (double)a[i][k] * (double)a[j][k];
            }
            p[i][j] = p[j][i] = (float)(s / N + (i == j ? 0.1 : 0.0));
        }
    }
}

/* Cholesky of the float matrix in double; returns the smallest pivot (<= 0: not PD). */
static double cholesky_min_pivot(float p[N][EKF_ROW_STRIDE])
{
    double l[N][N] = {{0.0}};
    double smallest = INFINITY;
    for (int j = 0; j < N; j++) {
        double d = (double)p[j][j];
        for (int k = 0; k < j; k++) {
            d -= l[j][k] * l[j][k];
        }
        smallest = fmin(smallest, d);
        if (!(d > 0.0)) {
            return d;
        }
        l[j][j] = sqrt(d);
        for (int i = j + 1; i < N; i++) {
            double s = (double)p[i][j];
            for (int k = 0; k < j; k++) {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s / l[j][j];
        }
    }
    return smallest;
}

/* Symmetric bit for bit (every pass gives an element and its mirror the same sum of the same
 * products), and the row padding still zero. */
static void assert_symmetric(float p[N][EKF_ROW_STRIDE])
{
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < i; j++) {
            if (!(p[i][j] == p[j][i])) {
                print_error("P[%d][%d] = %.9g but P[%d][%d] = %.9g\n", i, j, (double)p[i][j], j, i,
                            (double)p[j][i]);
                fail();
            }
        }
        for (int j = N; j < EKF_ROW_STRIDE; j++) {
            if (p[i][j] != 0.0f) {
                print_error("padding P[%d][%d] = %.9g\n", i, j, (double)p[i][j]);
                fail();
            }
        }
    }
}

typedef void (*step_fn)(ekf_t *ekf, const ekf_process_noise_t *noise, float dt);

static void rate_half(ekf_t *ekf, const ekf_process_noise_t *noise, float dt)
{
    ekf_predict_rate(ekf, noise, dt);
}

static void attitude_half(ekf_t *ekf, const ekf_process_noise_t *noise, float dt)
{
    (void)noise;
    ekf_propagate_attitude(ekf, dt);
}

/* F[i][j] = d step(x)_i / d x_j by central differences. Steps: h = 4 rad/s for the rates,
 * i.e. 4e-3 rad of rotation per sample, since Q exp(Omega dt) varies on the scale 1/dt in
 * Omega (truncation (h dt)^2 ~ 1e-5 relative); h = 1 for b and Q, in which the propagation
 * is exactly linear (Q' = Rm(dq) Q, not renormalised), so there the differences are exact
 * up to rounding and a large step only shrinks that. Float rounding of the propagated
 * values (~1.2e-7 of ~1) over 2h gives ~1.5e-8 for the rate columns (entries ~5e-4) and
 * ~1e-7 for the others (entries ~1). */
static void fd_jacobian(const ekf_t *ekf, step_fn step, const ekf_process_noise_t *noise,
                        double f[N][N])
{
    for (int j = 0; j < N; j++) {
        float h = j < EKF_BIAS ? 4.0f : 1.0f;
        ekf_t plus = *ekf, minus = *ekf;
        plus.x[j] += h;
        minus.x[j] -= h;
        double span = (double)plus.x[j] - (double)minus.x[j];
        step(&plus, noise, DT);
        step(&minus, noise, DT);
        for (int i = 0; i < N; i++) {
            f[i][j] = ((double)plus.x[i] - (double)minus.x[i]) / span;
        }
    }
}

static void discrete_noise(const ekf_process_noise_t *noise, double rate_half_qd[N],
                           double attitude_half_qd[N])
{
    double a = exp(-(double)DT / (double)noise->rate_time_constant_s);
    double sr = (double)noise->rate_sigma_radps, sb = (double)noise->bias_walk_radps_rthz;
    double sq = (double)noise->quat_walk_rthz;
    for (int i = 0; i < N; i++) {
        rate_half_qd[i] = i < EKF_BIAS   ? sr * sr * (1.0 - a * a)
                          : i < EKF_QUAT ? sb * sb * (double)DT
                                         : 0.0;
        attitude_half_qd[i] = i < EKF_QUAT ? 0.0 : sq * sq * (double)DT;
    }
}

static void assert_covariance_near(float actual[N][EKF_ROW_STRIDE], double expected[N][N],
                                   double tolerance, int which)
{
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++) {
            if (!(fabs((double)actual[i][j] - expected[i][j]) <= tolerance)) {
                print_error("case %d: P'[%d][%d] = %.9g, F P F^T + Qd = %.9g (off %.3g > %.3g)\n",
                            which, i, j, (double)actual[i][j], expected[i][j],
                            fabs((double)actual[i][j] - expected[i][j]), tolerance);
                fail();
            }
        }
    }
}

static void test_predict_covariance_is_fd_jacobian(void **state)
{
    (void)state;
    /* Each half of the prediction, and the whole, against P' = F P F^T + Qd with F from finite
     * differences of the state propagation (fd_jacobian) and Qd = diag(sigma^2 (1 - a^2),
     * walk_b^2 dt, 0) for the rate half, diag(0, 0, walk_q^2 dt) for the attitude half.
     * The filter's F uses the first-order B = dt/2 L(Q)[:, 1:] (docs/method.md); the exact
     * derivative of Q exp(Omega dt) adds Q [-dt^2 Omega / 4, ...], 5e-7 for |Omega| = 2 rad/s.
     * With P entries O(1) (up to ~3) the comparison is to 3e-6 absolute; the effects it must
     * see are far larger: the rate decay 1 - a = 2e-3, M - I ~ dt |Omega| = 3e-3, B ~ 5e-4,
     * a left instead of right product in M (~dt |Omega|). */
    test_rng_t rng = test_rng_seeded(701);
    ekf_process_noise_t loud = {0.5f, 1.5f, 0.3f, 0.2f};
    for (int n = 0; n < 50; n++) {
        const ekf_process_noise_t *noise = n % 2 ? &loud : &TUNING;
        ekf_t ekf;
        random_state(&rng, &ekf);
        /* Cache the process model for DT (the attitude half uses the cached walk_q^2 dt). */
        ekf_t cache = ekf;
        ekf_predict_rate(&cache, noise, DT);
        ekf.cached_dt_s = cache.cached_dt_s;
        ekf.rate_decay = cache.rate_decay;
        ekf.rate_var = cache.rate_var;
        ekf.bias_var = cache.bias_var;
        ekf.quat_var = cache.quat_var;
        random_spd(&rng, ekf.p);
        double p[N][N], qd_rate[N], qd_attitude[N];
        for (int i = 0; i < N; i++) {
            for (int j = 0; j < N; j++) {
                p[i][j] = (double)ekf.p[i][j];
            }
        }
        discrete_noise(noise, qd_rate, qd_attitude);

        /* Rate half. */
        double f_rate[N][N], expected[N][N];
        fd_jacobian(&ekf, rate_half, noise, f_rate);
        reference_sandwich(f_rate, p, qd_rate, expected);
        ekf_t after_rate = ekf;
        ekf_predict_rate(&after_rate, noise, DT);
        assert_covariance_near(after_rate.p, expected, 3e-6, n);
        assert_symmetric(after_rate.p);

        /* Attitude half, from the state after the rate half. */
        double f_attitude[N][N], p_mid[N][N];
        for (int i = 0; i < N; i++) {
            for (int j = 0; j < N; j++) {
                p_mid[i][j] = (double)after_rate.p[i][j];
            }
        }
        fd_jacobian(&after_rate, attitude_half, noise, f_attitude);
        reference_sandwich(f_attitude, p_mid, qd_attitude, expected);
        ekf_t after_both = after_rate;
        ekf_propagate_attitude(&after_both, DT);
        assert_covariance_near(after_both.p, expected, 3e-6, n);
        assert_symmetric(after_both.p);

        /* The whole prediction: F_att (F_rate P F_rate^T + Qd_rate) F_att^T + Qd_att, with
         * both Jacobians by differences from the original state's path. */
        double mid[N][N];
        reference_sandwich(f_rate, p, qd_rate, mid);
        reference_sandwich(f_attitude, mid, qd_attitude, expected);
        ekf_t whole = ekf;
        predict(&whole, noise, DT);
        assert_covariance_near(whole.p, expected, 3e-6, n);

        /* The FD Jacobians have the documented structure: a I on the rates, I on the bias and
         * the quaternion in the rate half; in the attitude half nothing from the bias, and the
         * rates and bias pass unchanged (FD noise: 1e-4 on the Q columns, 1e-6 elsewhere). */
        double a = exp(-(double)DT / (double)noise->rate_time_constant_s);
        for (int i = 0; i < N; i++) {
            for (int j = 0; j < N; j++) {
                double rate_expected = i == j ? (i < EKF_BIAS ? a : 1.0) : 0.0;
                assert_near((float)f_rate[i][j], (float)rate_expected,
                            j < EKF_QUAT ? 1e-6f : 1e-4f);
                if (i < EKF_QUAT || (j >= EKF_BIAS && j < EKF_QUAT)) {
                    assert_near((float)f_attitude[i][j], i == j ? 1.0f : 0.0f,
                                j < EKF_QUAT ? 1e-6f : 1e-4f);
                }
            }
        }
    }
}

static void test_process_noise_discretisation(void **state)
{
    (void)state;
    /* From P = 0 each half adds exactly its Qd: diag(sigma^2 (1 - a^2), walk_b^2 dt) for the
     * rate half, walk_q^2 dt on the quaternion for the attitude half (a few ulp relative:
     * expf and a handful of products; 1 - a^2 loses digits when a ~ 1: expf's ulp over
     * 1 - a^2 ~ 4e-3 is 3e-5 relative). */
    const ekf_process_noise_t cases[] = {TUNING, {0.2f, 3.0f, 0.01f, 0.02f}};
    const float dts[] = {1e-3f, 2.5e-3f};
    for (int c = 0; c < 2; c++) {
        for (int d = 0; d < 2; d++) {
            ekf_t ekf;
            ekf_init(&ekf, QUAT_IDENTITY, 0.0f, 0.0f, 0.0f);
            ekf.x[EKF_RATE] = 1.0f;
            ekf_predict_rate(&ekf, &cases[c], dts[d]);
            double a = exp(-(double)dts[d] / (double)cases[c].rate_time_constant_s);
            double sr = (double)cases[c].rate_sigma_radps;
            double sb = (double)cases[c].bias_walk_radps_rthz;
            double sq = (double)cases[c].quat_walk_rthz;
            for (int i = 0; i < N; i++) {
                for (int j = 0; j < N; j++) {
                    double expected = 0.0;
                    if (i == j && i < EKF_QUAT) {
                        expected =
                            i < EKF_BIAS ? sr * sr * (1.0 - a * a) : sb * sb * (double)dts[d];
                    }
                    assert_near(ekf.p[i][j], (float)expected, (float)(3e-5 * expected));
                }
            }
            /* The attitude half from P = 0 (the cached model kept). */
            memset(ekf.p, 0, sizeof ekf.p);
            ekf_propagate_attitude(&ekf, dts[d]);
            for (int i = 0; i < N; i++) {
                for (int j = 0; j < N; j++) {
                    double expected = i == j && i >= EKF_QUAT ? sq * sq * (double)dts[d] : 0.0;
                    assert_near(ekf.p[i][j], (float)expected, (float)(1e-6 * expected));
                }
            }
            /* The stationary variance of the discrete Gauss-Markov rate is sigma^2:
             * a^2 sigma^2 + sigma^2 (1 - a^2). */
            ekf_t stationary;
            ekf_init(&stationary, QUAT_IDENTITY, (float)(sr * sr), 0.0f, 0.0f);
            ekf_predict_rate(&stationary, &cases[c], dts[d]);
            assert_near(stationary.p[0][0], (float)(sr * sr), (float)(1e-6 * sr * sr));
        }
    }
}

static void test_process_model_recomputed_when_dt_changes(void **state)
{
    (void)state;
    ekf_t ekf;
    ekf_init(&ekf, QUAT_IDENTITY, 0.0f, 0.0f, 0.0f);
    ekf.x[EKF_RATE] = 1.0f;
    ekf_predict_rate(&ekf, &TUNING, 1e-3f);
    ekf_predict_rate(&ekf, &TUNING, 4e-3f);
    /* Omega = a(1 ms) a(4 ms) = exp(-5 ms / tau), a few ulp. */
    assert_near(ekf.x[EKF_RATE], (float)exp(-5e-3 / 0.5), 3e-7f);
    assert_near(ekf.rate_decay, (float)exp(-4e-3 / 0.5), 1.2e-7f);
    assert_near(ekf.bias_var, (float)(1e-10 * 4e-3), 1e-6f * (float)(1e-10 * 4e-3));
    assert_near(ekf.quat_var, (float)(1e-12 * 4e-3), 1e-6f * (float)(1e-12 * 4e-3));
    /* Back to 1 ms: recomputed again, not left at 4 ms. */
    ekf_predict_rate(&ekf, &TUNING, 1e-3f);
    assert_near(ekf.rate_decay, (float)exp(-1e-3 / 0.5), 1.2e-7f);
}

static void test_predict_state(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(702);
    for (int n = 0; n < 500; n++) {
        ekf_t ekf;
        random_state(&rng, &ekf);
        quat_t q = ekf_attitude(&ekf);
        vec3_t rate = ekf_rate(&ekf), bias = ekf_bias(&ekf);
        ekf_predict_rate(&ekf, &TUNING, DT);
        /* Omega' = exp(-dt/tau) Omega < Omega (docs/method.md: the printed eq 35 would make it
         * exp(+dt/tau) Omega): one product, 1 ulp, on a of 1 ulp. */
        float a = (float)exp(-(double)DT / 0.5);
        vec3_t decayed = vec3_scale(rate, a);
        assert_vec3_near(ekf_rate(&ekf), decayed, 2.4e-7f * 2.0f);
        assert_true(fabsf(ekf_rate(&ekf).x) < fabsf(rate.x));
        /* b' = b and, in the rate half, Q' = Q: bit-exact. */
        assert_vec3_near(ekf_bias(&ekf), bias, 0.0f);
        assert_quat_near(ekf_attitude(&ekf), q, 0.0f);

        vec3_t rate_used = ekf_rate(&ekf);
        ekf_propagate_attitude(&ekf, DT);
        /* The attitude half leaves rate and bias alone, bit-exact... */
        assert_vec3_near(ekf_rate(&ekf), rate_used, 0.0f);
        assert_vec3_near(ekf_bias(&ekf), bias, 0.0f);
        /* ...and gives Q' = Q exp(Omega dt): the body rate on the right (docs/method.md); one
         * product of a few ulp of values ~1. */
        double angle = test_norm_d(rate_used) * (double)DT;
        vec3_t axis = vec3_scale(rate_used, 1.0f / vec3_norm(rate_used));
        quat_t dq = test_quat_axis_angle(axis, angle);
        quat_t right = quat_multiply(q, dq), left = quat_multiply(dq, q);
        assert_quat_near(ekf_attitude(&ekf), right, 5e-7f);
        /* The printed order, exp(Omega dt) Q, differs by up to dt |Omega| ~ 3e-3 (it depends
         * on how far the rate is from Q's axis): where it differs by more than 10x the
         * tolerance, the state must not be it. */
        float gap = fmaxf(fmaxf(fabsf(right.w - left.w), fabsf(right.x - left.x)),
                          fmaxf(fabsf(right.y - left.y), fabsf(right.z - left.z)));
        if (gap > 5e-6f) {
            quat_t got = ekf_attitude(&ekf);
            float worst = fmaxf(fmaxf(fabsf(got.w - left.w), fabsf(got.x - left.x)),
                                fmaxf(fabsf(got.y - left.y), fabsf(got.z - left.z)));
            assert_true(worst > 4e-6f);
        }
    }
}

static void test_predict_long_horizon_decays_and_integrates(void **state)
{
    (void)state;
    /* 1 s (2 tau) of prediction only: the rate decays to e^-2 of its start, and since its
     * direction is fixed the attitude turns about it by |Omega0| dt sum_{k=1..N} a^k
     * = |Omega0| dt a (1 - a^N) / (1 - a) (each attitude half uses the decayed rate).
     * Float accumulation over 1000 steps: ~1000 * 0.5 ulp relative at worst, 6e-5. */
    ekf_t ekf;
    quat_t q0 = quat_normalise((quat_t){0.3f, -0.5f, 0.6f, 0.2f});
    ekf_init(&ekf, q0, 1.0f, 1e-3f, 1e-4f);
    vec3_t rate0 = {1.2f, -0.4f, 0.7f};
    ekf.x[EKF_RATE + 0] = rate0.x;
    ekf.x[EKF_RATE + 1] = rate0.y;
    ekf.x[EKF_RATE + 2] = rate0.z;
    for (int k = 0; k < 1000; k++) {
        predict(&ekf, &TUNING, DT);
    }
    double a = exp(-1e-3 / 0.5);
    double decay = pow(a, 1000.0);
    assert_true(fabs(decay - exp(-2.0)) < 1e-12);
    assert_vec3_near(ekf_rate(&ekf), vec3_scale(rate0, (float)decay), 6e-5f * 1.4f);
    double turned = test_norm_d(rate0) * 1e-3 * a * (1.0 - decay) / (1.0 - a);
    vec3_t axis = vec3_scale(rate0, 1.0f / vec3_norm(rate0));
    quat_t expected = quat_multiply(q0, test_quat_axis_angle(axis, turned));
    assert_same_rotation(ekf_attitude(&ekf), expected, 6e-5f);
    assert_true(cholesky_min_pivot(ekf.p) > 0.0);
    /* Stable: a full minute of prediction leaves the rate at ~e^-120, not e^+120. (P is not
     * checked for definiteness here: a minute of open-loop integration of a 1.5 rad/s rate
     * noise gives the quaternion block eigenvalues ~30 across Q and ~6e-11 (walk_q^2 t) along
     * it, a condition number beyond float resolution; the closed loop is tested below.) */
    for (int k = 0; k < 60000; k++) {
        predict(&ekf, &TUNING, DT);
    }
    assert_true(vec3_norm(ekf_rate(&ekf)) < 1e-30f);
    assert_symmetric(ekf.p);
    for (int i = 0; i < N; i++) {
        assert_true(isfinite(ekf.p[i][i]) && ekf.p[i][i] > 0.0f);
    }
    /* The rate variance settles at its stationary sigma^2 = 2.25 (from 1: the residual is
     * e^-240, nothing). The fixed point of P = a^2 P + sigma^2 (1 - a^2) in float carries the
     * relative error of the float 1 - a^2, ~3e-5 (see above): 1e-4. */
    assert_near(ekf.p[0][0], 2.25f, 2.25f * 1e-4f);
}

static void test_gyro_update_diagonal_touches_only_its_axis(void **state)
{
    (void)state;
    ekf_t ekf;
    ekf_init(&ekf, quat_normalise((quat_t){0.9f, 0.1f, -0.3f, 0.2f}), 1.0f, 9e-4f, 1e-4f);
    ekf.x[EKF_RATE + 0] = 0.1f;
    ekf.x[EKF_RATE + 1] = -0.2f;
    ekf.x[EKF_RATE + 2] = 0.3f;
    ekf_t before = ekf;
    const bool only_y[3] = {false, true, false};
    vec3_t gyro = {5.0f, 1.0f, -7.0f};
    ekf_update_gyro(&ekf, gyro, GYRO_VAR, only_y);
    for (int i = 0; i < N; i++) {
        if (i != EKF_RATE + 1 && i != EKF_BIAS + 1) {
            assert_true(ekf.x[i] == before.x[i]);
        }
        for (int j = 0; j < N; j++) {
            bool touched = (i == EKF_RATE + 1 || i == EKF_BIAS + 1) &&
                           (j == EKF_RATE + 1 || j == EKF_BIAS + 1);
            if (!touched) {
                assert_true(ekf.p[i][j] == before.p[i][j]);
            }
        }
    }
    /* With h = e_rate + e_bias: S = P_rr + P_bb + R, K = [P_rr, P_bb] / S. */
    double prr = 1.0, pbb = (double)9e-4f, r = (double)GYRO_VAR;
    double s = prr + pbb + r, innovation = 1.0 - (-0.2);
    assert_near(ekf.x[EKF_RATE + 1], (float)(-0.2 + prr / s * innovation), 3e-7f);
    assert_near(ekf.x[EKF_BIAS + 1], (float)(pbb / s * innovation), 3e-7f * (float)(pbb / s));
    assert_near(ekf.p[EKF_RATE + 1][EKF_RATE + 1], (float)(prr - prr * prr / s), 1e-6f);
    assert_near(ekf.p[EKF_BIAS + 1][EKF_BIAS + 1], (float)(pbb - pbb * pbb / s), 1e-9f);
    assert_near(ekf.p[EKF_RATE + 1][EKF_BIAS + 1], (float)(-prr * pbb / s), 1e-9f);
    assert_symmetric(ekf.p);

    /* No axis selected: nothing changes at all. */
    const bool none[3] = {false, false, false};
    ekf_t untouched = ekf;
    ekf_update_gyro(&ekf, gyro, GYRO_VAR, none);
    assert_memory_equal(&ekf, &untouched, sizeof ekf);
}

static void test_gyro_update_correlated_matches_kalman(void **state)
{
    (void)state;
    /* After predictions the rates are correlated with Q: an x-axis gyro update moves Omega_x,
     * b_x and Q, and leaves the uncorrelated Omega_y, Omega_z, b_y, b_z bit-exact. Values
     * against the double Kalman update of a random SPD P (all states correlated): a few ulp
     * relative to the O(1) entries. */
    test_rng_t rng = test_rng_seeded(703);
    ekf_t ekf;
    random_state(&rng, &ekf);
    for (int k = 0; k < 10; k++) {
        predict(&ekf, &TUNING, DT);
    }
    ekf_t before = ekf;
    const bool only_x[3] = {true, false, false};
    ekf_update_gyro(&ekf, (vec3_t){0.5f, 9.0f, 9.0f}, GYRO_VAR, only_x);
    const int unchanged[4] = {EKF_RATE + 1, EKF_RATE + 2, EKF_BIAS + 1, EKF_BIAS + 2};
    for (int u = 0; u < 4; u++) {
        assert_true(ekf.x[unchanged[u]] == before.x[unchanged[u]]);
    }
    assert_true(ekf.x[EKF_RATE] != before.x[EKF_RATE]);
    assert_true(ekf.x[EKF_BIAS] != before.x[EKF_BIAS]);
    for (int i = 0; i < 4; i++) {
        assert_true(ekf.x[EKF_QUAT + i] != before.x[EKF_QUAT + i]);
    }

    for (int n = 0; n < 100; n++) {
        random_state(&rng, &ekf);
        random_spd(&rng, ekf.p);
        double x[N], p[N][N];
        for (int i = 0; i < N; i++) {
            x[i] = (double)ekf.x[i];
            for (int j = 0; j < N; j++) {
                p[i][j] = (double)ekf.p[i][j];
            }
        }
        vec3_t gyro = test_random_vec3(&rng, -3.0f, 3.0f);
        const bool axes[3] = {n % 2 == 0, true, n % 3 != 0};
        const float z[3] = {gyro.x, gyro.y, gyro.z};
        ekf_update_gyro(&ekf, gyro, 0.05f, axes);
        for (int i = 0; i < 3; i++) {
            if (axes[i]) {
                double h[N] = {0};
                h[EKF_RATE + i] = 1.0;
                h[EKF_BIAS + i] = 1.0;
                reference_update_row(x, p, h, (double)0.05f,
                                     (double)z[i] - x[EKF_RATE + i] - x[EKF_BIAS + i]);
            }
        }
        for (int i = 0; i < N; i++) {
            assert_near(ekf.x[i], (float)x[i], 2e-6f);
            for (int j = 0; j < N; j++) {
                assert_near(ekf.p[i][j], (float)p[i][j], 2e-6f);
            }
        }
        assert_symmetric(ekf.p);
    }
}

static void test_attitude_update_sign_alignment(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(704);
    for (int n = 0; n < 200; n++) {
        ekf_t ekf;
        random_state(&rng, &ekf);
        for (int k = 0; k < 5; k++) {
            predict(&ekf, &TUNING, DT);
        }
        /* A measurement 0.05 rad from the state, given with either sign. */
        quat_t measured = quat_multiply(ekf_attitude(&ekf),
                                        test_quat_axis_angle(test_random_unit_vec3(&rng), 0.05));
        ekf_t positive = ekf, negative = ekf;
        ekf_update_attitude(&positive, measured, ATTITUDE_VAR);
        ekf_update_attitude(&negative, (quat_t){-measured.w, -measured.x, -measured.y, -measured.z},
                            ATTITUDE_VAR);
        /* Negation is exact, so the two updates are bit-identical. */
        assert_memory_equal(positive.x, negative.x, sizeof positive.x);
        assert_memory_equal(positive.p, negative.p, sizeof positive.p);
        /* Unit after the update (renormalised: 2 ulp). */
        assert_near(quat_norm(ekf_attitude(&positive)), 1.0f, 2.4e-7f);
        /* P_qq = 1e-4 against R = 1e-6: the state moves ~99% of the way to the measurement,
         * and does not jump to the far side of the double cover. */
        assert_true(quat_dot(ekf_attitude(&positive), measured) > 0.0f);
        assert_true(quat_angle_between(ekf_attitude(&positive), measured) < 0.05f * 0.05f);
        assert_symmetric(positive.p);
        /* Against the double Kalman reference (four scalar updates, then the renormalisation):
         * each update moves the state by ~0.05 with a gain ~0.99 of a few ulp, four of them
         * and the renormalisation: ~16 ulp of values ~1, 2e-6. */
        double x[N], p[N][N];
        for (int i = 0; i < N; i++) {
            x[i] = (double)ekf.x[i];
            for (int j = 0; j < N; j++) {
                p[i][j] = (double)ekf.p[i][j];
            }
        }
        const float z[4] = {measured.w, measured.x, measured.y, measured.z};
        for (int i = 0; i < 4; i++) {
            double h[N] = {0};
            h[EKF_QUAT + i] = 1.0;
            reference_update_row(x, p, h, (double)ATTITUDE_VAR, (double)z[i] - x[EKF_QUAT + i]);
        }
        double norm = sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9]);
        for (int i = 0; i < N; i++) {
            double expected = i >= EKF_QUAT ? x[i] / norm : x[i];
            assert_near(positive.x[i], (float)expected, 2e-6f);
        }
    }
}

static void test_attitude_update_far_side_measurement(void **state)
{
    (void)state;
    /* The measurement arrives as -q of a rotation close to the state: without alignment the
     * innovation would be ~2 per component and the state would collapse towards zero. */
    ekf_t ekf;
    quat_t q = quat_normalise((quat_t){0.5f, 0.5f, -0.5f, 0.4f});
    ekf_init(&ekf, q, 1.0f, 1e-3f, 1e-4f);
    ekf_update_attitude(&ekf, (quat_t){-q.w, -q.x, -q.y, -q.z}, ATTITUDE_VAR);
    /* Measured exactly the state: nothing to move, a few ulp. */
    assert_quat_near(ekf_attitude(&ekf), q, 3e-7f);
}

static void test_covariance_stays_spd_long_run(void **state)
{
    (void)state;
    /* 100 s at 1 kHz (100k predict + update cycles) with the section 4 tuning, a wandering
     * true rate up to ~3 rad/s, a drifting bias, noisy gyros and noisy attitude
     * measurements, blocks of gyro-only updates (the saturation gate) and single gyro axes
     * dropped. P must stay symmetric (bit-exact) and positive definite (double Cholesky of
     * the float P) throughout, and the estimate must keep tracking. */
    test_rng_t rng = test_rng_seeded(705);
    quat_t truth = test_random_quat(&rng);
    vec3_t rate = {0.0f, 0.0f, 0.0f};
    vec3_t bias = {0.01f, -0.02f, 0.015f};
    ekf_t ekf;
    ekf_init(&ekf, truth, 1.0f, 0.03f * 0.03f, 1e-4f);
    double smallest_pivot = INFINITY;
    float worst_tracking = 0.0f;
    const float gyro_noise = 7e-3f * 1.7320508f; /* uniform with sigma 7e-3 */
    const float quat_noise = 1e-3f * 1.7320508f;
    for (int k = 0; k < 100000; k++) {
        /* Rate: a mean-reverting random walk; attitude integrated with the true body rate. */
        rate = vec3_add(vec3_scale(rate, 0.9995f), test_random_vec3(&rng, -0.1f, 0.1f));
        truth =
            quat_normalise(quat_multiply(truth, quat_from_rotation_vector(vec3_scale(rate, DT))));
        bias = vec3_add(bias, test_random_vec3(&rng, -1e-6f, 1e-6f));

        /* The pipeline's order (ekf.h). */
        ekf_predict_rate(&ekf, &TUNING, DT);
        vec3_t gyro =
            vec3_add(vec3_add(rate, bias), test_random_vec3(&rng, -gyro_noise, gyro_noise));
        const bool axes[3] = {k % 997 != 0, k % 1009 != 0, true};
        ekf_update_gyro(&ekf, gyro, GYRO_VAR, axes);
        ekf_propagate_attitude(&ekf, DT);
        bool gated = (k / 50) % 40 == 7; /* 50 ms of every 2 s */
        if (!gated) {
            quat_t noisy = {truth.w + test_uniform(&rng, -quat_noise, quat_noise),
                            truth.x + test_uniform(&rng, -quat_noise, quat_noise),
                            truth.y + test_uniform(&rng, -quat_noise, quat_noise),
                            truth.z + test_uniform(&rng, -quat_noise, quat_noise)};
            noisy = quat_normalise(noisy);
            /* Either sign, as Gauss-Newton may deliver. */
            if (k % 3 == 0) {
                noisy = (quat_t){-noisy.w, -noisy.x, -noisy.y, -noisy.z};
            }
            ekf_update_attitude(&ekf, noisy, ATTITUDE_VAR);
        }
        if (k % 500 == 0 || k == 99999) {
            assert_symmetric(ekf.p);
            double pivot = cholesky_min_pivot(ekf.p);
            if (!(pivot > 0.0)) {
                print_error("cycle %d: P not positive definite (pivot %.3g)\n", k, pivot);
                fail();
            }
            smallest_pivot = fmin(smallest_pivot, pivot);
            for (int i = 0; i < N; i++) {
                assert_true(ekf.p[i][i] > 0.0f);
            }
            if (k > 5000) {
                worst_tracking =
                    fmaxf(worst_tracking, quat_angle_between(ekf_attitude(&ekf), truth));
            }
        }
    }
    print_message("smallest Cholesky pivot %.3g, worst attitude error %.3g rad\n", smallest_pivot,
                  (double)worst_tracking);
    /* Tracking: with 1e-3 per-component measurement noise at 1 kHz the attitude stays within
     * a few mrad. */
    assert_true(worst_tracking < 5e-3f);
}

static void test_bias_converges_constant_rate(void **state)
{
    (void)state;
    /* Constant true rate, gyro = w + b without noise, attitude measurements from the truth
     * integrated exactly (in double: a fixed axis, so Q(t) = Q0 exp(w t)); the pipeline's
     * order, section 4 tuning. The bias starts 0.027 rad/s off. docs/benchmarks.md reports
     * "within 2e-3 rad/s after 0.4 s" for noisy data; here, noise-free, measured: 5.5e-5 at
     * 0.4 s, then wandering in 1.5e-5..5.7e-5 up to 5 s (the Gauss-Markov model decays the
     * rate every sample and the gyro update puts part of that deficit into the bias; plus
     * float rounding). Bounds: 2e-4 at 0.4 s, 1e-4 from then on. */
    const vec3_t w = {0.3f, -0.5f, 0.8f};
    const vec3_t b = {0.02f, -0.01f, 0.015f};
    const quat_t q0 = quat_normalise((quat_t){0.7f, 0.2f, -0.4f, 0.5f});
    vec3_t axis = vec3_scale(w, 1.0f / vec3_norm(w));
    double speed = test_norm_d(w);
    ekf_t ekf;
    ekf_init(&ekf, q0, 1.0f, 0.03f * 0.03f, 1e-4f);
    const bool all[3] = {true, true, true};
    float worst_after = 0.0f;
    for (int k = 1; k <= 5000; k++) {
        ekf_predict_rate(&ekf, &TUNING, DT);
        ekf_update_gyro(&ekf, vec3_add(w, b), GYRO_VAR, all);
        ekf_propagate_attitude(&ekf, DT);
        quat_t truth = quat_multiply(q0, test_quat_axis_angle(axis, speed * 1e-3 * k));
        ekf_update_attitude(&ekf, truth, ATTITUDE_VAR);
        float error = vec3_norm(vec3_sub(ekf_bias(&ekf), b));
        if (k == 400) {
            print_message("bias error after 0.4 s: %.3g rad/s\n", (double)error);
            assert_true(error < 2e-4f);
        }
        if (k >= 400) {
            worst_after = fmaxf(worst_after, error);
            /* The rate state carries the true rate (the gyro pins rate + bias). */
            assert_true(vec3_norm(vec3_sub(ekf_rate(&ekf), w)) < 1e-4f);
            assert_true(quat_angle_between(ekf_attitude(&ekf), truth) < 1e-4f);
        }
    }
    print_message("worst bias error 0.4-5 s: %.3g rad/s\n", (double)worst_after);
    assert_true(worst_after < 1e-4f);
}

static void test_bias_without_attitude_is_not_observable(void **state)
{
    (void)state;
    /* The same run with gyro updates only: rate + bias is pinned, their split is not, so the
     * bias stays near its start (0). This is what makes the previous test meaningful: there
     * the attitude measurements are what moved the bias. */
    const vec3_t w = {0.3f, -0.5f, 0.8f};
    const vec3_t b = {0.02f, -0.01f, 0.015f};
    ekf_t ekf;
    ekf_init(&ekf, QUAT_IDENTITY, 1.0f, 0.03f * 0.03f, 1e-4f);
    const bool all[3] = {true, true, true};
    for (int k = 1; k <= 1000; k++) {
        ekf_predict_rate(&ekf, &TUNING, DT);
        ekf_update_gyro(&ekf, vec3_add(w, b), GYRO_VAR, all);
        ekf_propagate_attitude(&ekf, DT);
    }
    assert_true(vec3_norm(vec3_sub(ekf_bias(&ekf), b)) > 0.01f);
    assert_vec3_near(vec3_add(ekf_rate(&ekf), ekf_bias(&ekf)), vec3_add(w, b), 1e-3f);
}

/* The whitened three-row update equals the textbook batch update with h = rows 1-3 of
 * L(Q*) on the quaternion and R = information^-1, computed here in double. */
static void test_attitude_information_update_matches_batch_kalman(void **state)
{
    (void)state;
    test_rng_t rng = {0x1f0a7e2u};
    for (int trial = 0; trial < 20; trial++) {
        ekf_t ekf;
        random_state(&rng, &ekf);
        random_spd(&rng, ekf.p);
        /* information = B B^T + I, eigenvalues ~1-10: float error stays ~1e-6. */
        float info[3][3], b[3][3];
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                b[i][j] = test_uniform(&rng, -1.5f, 1.5f);
            }
        }
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                float sum = i == j ? 1.0f : 0.0f;
                for (int k = 0; k < 3; k++) {
                    sum += b[i][k] * b[j][k];
                }
                info[i][j] = sum;
            }
        }
        quat_t q = ekf_attitude(&ekf);
        quat_t measured =
            quat_multiply(q, quat_from_rotation_vector(test_random_vec3(&rng, -0.05f, 0.05f)));

        /* Reference in double. */
        double h[3][N] = {{0.0}};
        const double m[3][4] = {
            {-q.x, q.w, q.z, -q.y}, {-q.y, -q.z, q.w, q.x}, {-q.z, q.y, -q.x, q.w}};
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 4; j++) {
                h[i][EKF_QUAT + j] = m[i][j];
            }
        }
        quat_t rel = quat_multiply(quat_conjugate(q), measured);
        double v[3] = {rel.x, rel.y, rel.z};
        double ph[N][3], s[3][3];
        for (int k = 0; k < N; k++) {
            for (int i = 0; i < 3; i++) {
                double sum = 0.0;
                for (int j = 0; j < N; j++) {
                    sum += (double)ekf.p[k][j] * h[i][j];
                }
                ph[k][i] = sum;
            }
        }
        /* S = H P H^T + info^-1, info^-1 by the adjugate. */
        double id[3][3];
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                id[i][j] = info[i][j];
            }
        }
        double det = id[0][0] * (id[1][1] * id[2][2] - id[1][2] * id[2][1]) -
                     id[0][1] * (id[1][0] * id[2][2] - id[1][2] * id[2][0]) +
                     id[0][2] * (id[1][0] * id[2][1] - id[1][1] * id[2][0]);
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                int i1 = (j + 1) % 3, i2 = (j + 2) % 3, j1 = (i + 1) % 3, j2 = (i + 2) % 3;
                double sum = (id[i1][j1] * id[i2][j2] - id[i1][j2] * id[i2][j1]) / det;
                for (int k = 0; k < N; k++) {
                    sum += h[i][k] * ph[k][j];
                }
                s[i][j] = sum;
            }
        }
        /* K = P H^T S^-1 by Gauss-Jordan on S. */
        double a[3][3 + N];
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                a[i][j] = s[i][j];
            }
            for (int k = 0; k < N; k++) {
                a[i][3 + k] = ph[k][i];
            }
        }
        for (int c = 0; c < 3; c++) {
            double pivot = a[c][c];
            for (int j = 0; j < 3 + N; j++) {
                a[c][j] /= pivot;
            }
            for (int r = 0; r < 3; r++) {
                if (r != c) {
                    double f = a[r][c];
                    for (int j = 0; j < 3 + N; j++) {
                        a[r][j] -= f * a[c][j];
                    }
                }
            }
        }
        /* a[i][3 + k] = (S^-1 H P)_ik = K_ki. */
        double x_ref[N], p_ref[N][N];
        for (int k = 0; k < N; k++) {
            double dx = 0.0;
            for (int i = 0; i < 3; i++) {
                dx += a[i][3 + k] * v[i];
            }
            x_ref[k] = (double)ekf.x[k] + dx;
            for (int j = 0; j < N; j++) {
                double sum = 0.0;
                for (int i = 0; i < 3; i++) {
                    sum += a[i][3 + k] * ph[j][i];
                }
                p_ref[k][j] = (double)ekf.p[k][j] - sum;
            }
        }
        double norm = sqrt(x_ref[6] * x_ref[6] + x_ref[7] * x_ref[7] + x_ref[8] * x_ref[8] +
                           x_ref[9] * x_ref[9]);
        for (int j = 0; j < 4; j++) {
            x_ref[EKF_QUAT + j] /= norm;
        }

        assert_true(ekf_update_attitude_information(&ekf, measured, info));
        /* Entries O(1) through ~30 float operations: ~1e-5 covers them with margin. */
        for (int k = 0; k < N; k++) {
            assert_near(ekf.x[k], (float)x_ref[k], 1e-5f);
            for (int j = 0; j < N; j++) {
                assert_near(ekf.p[k][j], (float)p_ref[k][j], 1e-5f);
            }
        }
    }
}

static void test_attitude_information_update_refuses_non_positive_information(void **state)
{
    (void)state;
    test_rng_t rng = {0x5eedu};
    ekf_t ekf;
    random_state(&rng, &ekf);
    ekf_t before = ekf;
    float singular[3][3] = {{1.0f, 0.0f, 0.0f}, {0.0f, 0.0f, 0.0f}, {0.0f, 0.0f, 1.0f}};
    float not_finite[3][3] = {{NAN, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, {0.0f, 0.0f, 1.0f}};
    quat_t q = ekf_attitude(&ekf);
    assert_false(ekf_update_attitude_information(&ekf, q, singular));
    assert_false(ekf_update_attitude_information(&ekf, q, not_finite));
    assert_memory_equal(&ekf, &before, sizeof ekf);
}

static void test_attitude_information_update_sign_and_zero_innovation(void **state)
{
    (void)state;
    test_rng_t rng = {0xab5u};
    float info[3][3] = {{1e4f, 0.0f, 0.0f}, {0.0f, 2e4f, 0.0f}, {0.0f, 0.0f, 5e3f}};
    ekf_t a, b;
    random_state(&rng, &a);
    quat_t q = ekf_attitude(&a);
    quat_t measured = quat_multiply(q, quat_from_rotation_vector((vec3_t){0.01f, -0.02f, 0.005f}));
    b = a;
    assert_true(ekf_update_attitude_information(&a, measured, info));
    assert_true(ekf_update_attitude_information(
        &b, (quat_t){-measured.w, -measured.x, -measured.y, -measured.z}, info));
    assert_memory_equal(a.x, b.x, sizeof a.x);
    /* The state's own attitude moves nothing but shrinks P: with sigma 1e-4 on all three
     * axes against 1e-2 before, the quaternion block keeps only the variance along Q itself
     * (its norm direction, which a rotation does not measure): a quarter of the trace. */
    ekf_t c;
    random_state(&rng, &c);
    float precise[3][3] = {{1e8f, 0.0f, 0.0f}, {0.0f, 1e8f, 0.0f}, {0.0f, 0.0f, 1e8f}};
    float before = 0.0f, after = 0.0f;
    for (int j = 0; j < 4; j++) {
        before += c.p[EKF_QUAT + j][EKF_QUAT + j];
    }
    float x_before[N];
    memcpy(x_before, c.x, sizeof x_before);
    assert_true(ekf_update_attitude_information(&c, ekf_attitude(&c), precise));
    for (int k = 0; k < N; k++) {
        assert_near(c.x[k], x_before[k], 1e-6f);
    }
    for (int j = 0; j < 4; j++) {
        after += c.p[EKF_QUAT + j][EKF_QUAT + j];
    }
    assert_near(after, 0.25f * before, 0.01f * before);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_predict_covariance_is_fd_jacobian),
        cmocka_unit_test(test_process_noise_discretisation),
        cmocka_unit_test(test_process_model_recomputed_when_dt_changes),
        cmocka_unit_test(test_predict_state),
        cmocka_unit_test(test_predict_long_horizon_decays_and_integrates),
        cmocka_unit_test(test_gyro_update_diagonal_touches_only_its_axis),
        cmocka_unit_test(test_gyro_update_correlated_matches_kalman),
        cmocka_unit_test(test_attitude_update_sign_alignment),
        cmocka_unit_test(test_attitude_update_far_side_measurement),
        cmocka_unit_test(test_covariance_stays_spd_long_run),
        cmocka_unit_test(test_bias_converges_constant_rate),
        cmocka_unit_test(test_bias_without_attitude_is_not_observable),
        cmocka_unit_test(test_attitude_information_update_matches_batch_kalman),
        cmocka_unit_test(test_attitude_information_update_refuses_non_positive_information),
        cmocka_unit_test(test_attitude_information_update_sign_and_zero_innovation),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
