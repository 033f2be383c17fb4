/* The fixed-point Gauss-Newton attitude (armpose/fixed/fixed_attitude.h) against the float
 * build it twins (attitude_gauss_newton.c) and against a double-precision copy of the same
 * algorithm, written out below, on the very inputs the fixed code sees (its Q formats,
 * dequantised). The double copy measures the fixed arithmetic's own error; the float build
 * is compared as required, and its differences are mostly its own float rounding,
 * which the float-vs-double figure printed next to each shows.
 *
 * Measurements are plausible ones: attitudes anywhere on SO(3), elbow sine in [-1, 1],
 * gravity R^T g0 plus Gaussian noise of 0.05 m/s^2 per axis, wrist R w0' plus 1e-4 m, the
 * weights of estimator_config_default (1/0.045 s^2/m, 1/2e-4 1/m: blocks of J^T W J ~2e5
 * and ~3e7). Every test prints its measured worst error next to the bound it asserts
 * (about 1.5x the worst over these seeds, rounded up). */
#include "test_support.h"

#include <math.h>
#include <stdio.h>

#include "armpose/attitude_gauss_newton.h"
#include "armpose/estimator.h"
#include "armpose/fixed/fixed_attitude.h"
#include "armpose/fixed/fixed_math.h"

#define PI 3.14159265358979323846
#define DEG (PI / 180.0)
#define LU 0.30
#define LF 0.27

/* ---- the double-precision twin of attitude_gauss_newton.c ---- */

typedef struct {
    double wg2, ww2, damping, tol_sq, g;
} ref_solver_t;

typedef struct {
    double g[3], w[3], u[3];
} ref_measurement_t;

typedef struct {
    quat_d q;
    double cost;
    double information[3][3];
    uint32_t iterations;
    bool converged;
} ref_fit_t;

static void dq_matrix(quat_d q, double m[3][3])
{
    m[0][0] = 1.0 - 2.0 * (q.y * q.y + q.z * q.z);
    m[0][1] = 2.0 * (q.x * q.y - q.w * q.z);
    m[0][2] = 2.0 * (q.x * q.z + q.w * q.y);
    m[1][0] = 2.0 * (q.x * q.y + q.w * q.z);
    m[1][1] = 1.0 - 2.0 * (q.x * q.x + q.z * q.z);
    m[1][2] = 2.0 * (q.y * q.z - q.w * q.x);
    m[2][0] = 2.0 * (q.x * q.z - q.w * q.y);
    m[2][1] = 2.0 * (q.y * q.z + q.w * q.x);
    m[2][2] = 1.0 - 2.0 * (q.x * q.x + q.y * q.y);
}

/* The rotation angle between two attitudes, double cover folded: 2 atan2(|vec|, |w|) of
 * p* q, accurate near zero where acos is not. */
static double dq_angle(quat_d p, quat_d q)
{
    quat_d d = quat_d_multiply((quat_d){p.w, -p.x, -p.y, -p.z}, q);
    return 2.0 * atan2(sqrt(d.x * d.x + d.y * d.y + d.z * d.z), fabs(d.w));
}

static void cross_d(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* g^, g - g^ and R^T w - w0' at a unit q. */
static void ref_residuals(const ref_solver_t *s, const ref_measurement_t *m, quat_d q, double gh[3],
                          double rg[3], double rw[3])
{
    double r[3][3];
    dq_matrix(q, r);
    for (int i = 0; i < 3; i++) {
        gh[i] = s->g * r[2][i];
        rg[i] = m->g[i] - gh[i];
        rw[i] = r[0][i] * m->w[0] + r[1][i] * m->w[1] + r[2][i] * m->w[2] - m->u[i];
    }
}

static double ref_cost_of(const ref_solver_t *s, const double rg[3], const double rw[3])
{
    return 0.5 * (s->wg2 * (rg[0] * rg[0] + rg[1] * rg[1] + rg[2] * rg[2]) +
                  s->ww2 * (rw[0] * rw[0] + rw[1] * rw[1] + rw[2] * rw[2]));
}

/* The cost at q taken as it is (the rotation matrix of a unit quaternion's formula, as the
 * fixed code's): a Q1.30 quaternion is unit only to ~1e-9, which alone moves the wrist
 * residual by ~1e-9 m and the cost by ~1e-6 at the minimum. */
static double ref_cost(const ref_solver_t *s, const ref_measurement_t *m, quat_d q)
{
    double gh[3], rg[3], rw[3];
    ref_residuals(s, m, q, gh, rg, rw);
    return ref_cost_of(s, rg, rw);
}

static void add_cross_gram_d(double a[3][3], const double u[3], double scale)
{
    double n2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            a[i][j] += scale * ((i == j ? n2 : 0.0) - u[i] * u[j]);
        }
    }
}

static bool solve3_d(double a[3][3], const double b[3], double x[3])
{
    double c00 = a[1][1] * a[2][2] - a[1][2] * a[2][1];
    double c01 = a[1][2] * a[2][0] - a[1][0] * a[2][2];
    double c02 = a[1][0] * a[2][1] - a[1][1] * a[2][0];
    double det = a[0][0] * c00 + a[0][1] * c01 + a[0][2] * c02;
    if (!(det > 0.0)) {
        return false;
    }
    double c11 = a[0][0] * a[2][2] - a[0][2] * a[2][0];
    double c12 = a[0][2] * a[1][0] - a[0][0] * a[1][2];
    double c22 = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    x[0] = (c00 * b[0] + c01 * b[1] + c02 * b[2]) / det;
    x[1] = (c01 * b[0] + c11 * b[1] + c12 * b[2]) / det;
    x[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det;
    return true;
}

static ref_fit_t ref_gauss_newton(const ref_solver_t *s, const ref_measurement_t *m, quat_d start,
                                  uint32_t max_iterations)
{
    ref_fit_t fit = {quat_d_normalise(start), 0.0, {{0.0}}, 0, false};
    double gh[3], rg[3], rw[3];
    ref_residuals(s, m, fit.q, gh, rg, rw);
    while (fit.iterations < max_iterations) {
        double a[3][3] = {{0.0}};
        add_cross_gram_d(a, m->u, 4.0 * s->ww2);
        add_cross_gram_d(a, gh, 4.0 * s->wg2);
        double damping = s->damping * (a[0][0] + a[1][1] + a[2][2]) / 3.0;
        for (int i = 0; i < 3; i++) {
            a[i][i] += damping;
        }
        double cg[3], cw[3], b[3], v[3];
        cross_d(gh, rg, cg);
        cross_d(m->u, rw, cw);
        for (int i = 0; i < 3; i++) {
            b[i] = 2.0 * s->wg2 * cg[i] - 2.0 * s->ww2 * cw[i];
        }
        if (!solve3_d(a, b, v)) {
            break;
        }
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                fit.information[i][j] = a[i][j];
            }
        }
        fit.q = quat_d_normalise(quat_d_multiply(fit.q, (quat_d){1.0, -v[0], -v[1], -v[2]}));
        fit.iterations++;
        ref_residuals(s, m, fit.q, gh, rg, rw);
        if (v[0] * v[0] + v[1] * v[1] + v[2] * v[2] < s->tol_sq) {
            fit.converged = true;
            break;
        }
    }
    fit.cost = ref_cost_of(s, rg, rw);
    return fit;
}

static const quat_d REF_STARTS[12] = {
    {1, 0, 0, 0},      {0, 1, 0, 0},       {0, 0, 1, 0},       {0, 0, 0, 1},
    {.5, .5, .5, .5},  {.5, .5, .5, -.5},  {.5, .5, -.5, .5},  {.5, .5, -.5, -.5},
    {.5, -.5, .5, .5}, {.5, -.5, .5, -.5}, {.5, -.5, -.5, .5}, {.5, -.5, -.5, -.5},
};

static ref_fit_t ref_global_fit(const ref_solver_t *s, const ref_measurement_t *m,
                                uint32_t max_iterations)
{
    ref_fit_t best = ref_gauss_newton(s, m, REF_STARTS[0], max_iterations);
    for (int i = 1; i < 12; i++) {
        ref_fit_t fit = ref_gauss_newton(s, m, REF_STARTS[i], max_iterations);
        if (fit.cost < best.cost) {
            best = fit;
        }
    }
    return best;
}

/* ---- conversions and cases ---- */

static fx_quat_t fx_from_dq(quat_d q)
{
    return (fx_quat_t){fx_from_double(q.w, 30), fx_from_double(q.x, 30), fx_from_double(q.y, 30),
                       fx_from_double(q.z, 30)};
}

static quat_d dq_from_fx(fx_quat_t q)
{
    return (quat_d){fx_to_double(q.w, 30), fx_to_double(q.x, 30), fx_to_double(q.y, 30),
                    fx_to_double(q.z, 30)};
}

static quat_d dq_from_f(quat_t q)
{
    return (quat_d){(double)q.w, (double)q.x, (double)q.y, (double)q.z};
}

static quat_t f_from_dq(quat_d q)
{
    return (quat_t){(float)q.w, (float)q.x, (float)q.y, (float)q.z};
}

static double uniform_d(test_rng_t *rng, double lo, double hi)
{
    double a = (double)test_uniform(rng, 0.0f, 1.0f);
    double b = (double)test_uniform(rng, 0.0f, 1.0f);
    return lo + (hi - lo) * (a + b / 16777216.0);
}

static double gaussian(test_rng_t *rng)
{
    double u1 = uniform_d(rng, 1e-12, 1.0), u2 = uniform_d(rng, 0.0, 2.0 * PI);
    return sqrt(-2.0 * log(u1)) * cos(u2);
}

/* q turned by angle about a uniformly random axis. */
static quat_d dq_offset(test_rng_t *rng, quat_d q, double angle)
{
    vec3_t axis = test_random_unit_vec3(rng);
    double s = sin(0.5 * angle);
    return quat_d_multiply(
        q, (quat_d){cos(0.5 * angle), s * (double)axis.x, s * (double)axis.y, s * (double)axis.z});
}

typedef struct {
    attitude_solver_t fl;
    fx_attitude_solver_t fx;
    ref_solver_t ref;
} solvers_t;

static solvers_t make_solvers(double gravity_weight, double wrist_weight)
{
    estimator_config_t c;
    estimator_config_default(&c);
    solvers_t s;
    s.fl = (attitude_solver_t){(float)gravity_weight, (float)wrist_weight, c.gn_damping,
                               c.gn_step_tolerance, c.gravity_mps2};
    fx_attitude_solver_from_float(&s.fx, &s.fl);
    /* The double twin solves the fixed code's problem: its weights, dequantised. */
    s.ref = (ref_solver_t){
        fx_scaled_to_double(s.fx.gravity_weight_sq), fx_scaled_to_double(s.fx.wrist_weight_sq),
        fx_scaled_to_double(s.fx.damping), fx_scaled_to_double(s.fx.step_tolerance_sq),
        fx_to_double(s.fx.gravity, FX_ACCEL_FRAC)};
    return s;
}

/* The estimator's weighting, 1 / gn_gravity_sigma_mps2 and 1 / gn_wrist_sigma_m. */
static solvers_t default_solvers(void)
{
    estimator_config_t c;
    estimator_config_default(&c);
    return make_solvers(1.0 / (double)c.gn_gravity_sigma_mps2, 1.0 / (double)c.gn_wrist_sigma_m);
}

typedef struct {
    quat_d truth;
    attitude_measurement_t fl;
    fx_attitude_measurement_t fx;
    ref_measurement_t ref; /* fx, dequantised */
} case_t;

static case_t case_from(quat_d truth, const double g[3], const double w[3], const double u[3])
{
    case_t c;
    c.truth = truth;
    c.fl.gravity = (vec3_t){(float)g[0], (float)g[1], (float)g[2]};
    c.fl.wrist = (vec3_t){(float)w[0], (float)w[1], (float)w[2]};
    c.fl.wrist_upper_arm = (vec3_t){(float)u[0], (float)u[1], (float)u[2]};
    c.fx.gravity =
        (fx_vec3_t){fx_from_double(g[0], FX_ACCEL_FRAC), fx_from_double(g[1], FX_ACCEL_FRAC),
                    fx_from_double(g[2], FX_ACCEL_FRAC)};
    c.fx.wrist =
        (fx_vec3_t){fx_from_double(w[0], FX_LENGTH_FRAC), fx_from_double(w[1], FX_LENGTH_FRAC),
                    fx_from_double(w[2], FX_LENGTH_FRAC)};
    c.fx.wrist_upper_arm =
        (fx_vec3_t){fx_from_double(u[0], FX_LENGTH_FRAC), fx_from_double(u[1], FX_LENGTH_FRAC),
                    fx_from_double(u[2], FX_LENGTH_FRAC)};
    const int32_t *gx = &c.fx.gravity.x, *wx = &c.fx.wrist.x, *ux = &c.fx.wrist_upper_arm.x;
    for (int i = 0; i < 3; i++) {
        c.ref.g[i] = fx_to_double(gx[i], FX_ACCEL_FRAC);
        c.ref.w[i] = fx_to_double(wx[i], FX_LENGTH_FRAC);
        c.ref.u[i] = fx_to_double(ux[i], FX_LENGTH_FRAC);
    }
    return c;
}

/* A random attitude and elbow sine, g = R^T g0 + noise, w = R w0' + noise. */
static case_t random_case(test_rng_t *rng, double g0, double g_noise, double w_noise)
{
    quat_d truth = quat_d_normalise(dq_from_f(test_random_quat(rng)));
    double s = uniform_d(rng, -1.0, 1.0);
    double u[3] = {LF * sqrt(1.0 - s * s), 0.0, -LU - LF * s};
    double r[3][3], g[3], w[3];
    dq_matrix(truth, r);
    for (int i = 0; i < 3; i++) {
        g[i] = g0 * r[2][i] + g_noise * gaussian(rng);
        w[i] = r[i][0] * u[0] + r[i][1] * u[1] + r[i][2] * u[2] + w_noise * gaussian(rng);
    }
    return case_from(truth, g, w, u);
}

static double information_d(const fx_attitude_fit_t *fit, int i, int j)
{
    return ldexp((double)fit->information[i][j], fit->information_exp);
}

/* max |a - b| / max |b| over the matrix. */
static double matrix_error(double a[3][3], double b[3][3])
{
    double top = 0.0, worst = 0.0;
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            top = fmax(top, fabs(b[i][j]));
            worst = fmax(worst, fabs(a[i][j] - b[i][j]));
        }
    }
    return worst / top;
}

/* Condition number of a symmetric positive definite 3x3 by cyclic Jacobi rotations. */
static double condition_number(double m[3][3])
{
    double a[3][3];
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            a[i][j] = m[i][j];
        }
    }
    for (int sweep = 0; sweep < 30; sweep++) {
        for (int p = 0; p < 2; p++) {
            for (int q = p + 1; q < 3; q++) {
                if (fabs(a[p][q]) < 1e-300) {
                    continue;
                }
                double theta = 0.5 * atan2(2.0 * a[p][q], a[q][q] - a[p][p]);
                double c = cos(theta), s = sin(theta);
                for (int k = 0; k < 3; k++) {
                    double akp = a[k][p], akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for (int k = 0; k < 3; k++) {
                    double apk = a[p][k], aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
            }
        }
    }
    double lo = fmin(a[0][0], fmin(a[1][1], a[2][2])), hi = fmax(a[0][0], fmax(a[1][1], a[2][2]));
    return hi / lo;
}

static void fx_information(const fx_attitude_fit_t *fit, double out[3][3])
{
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            out[i][j] = information_d(fit, i, j);
        }
    }
}

/* What every fit must satisfy: a unit attitude, an exactly symmetric information whose
 * largest entry keeps 30 bits (fx_cholesky's input), a normalised cost. */
static void check_fit_form(const fx_attitude_fit_t *fit)
{
    double n2 = (double)fx_quat_dot(fit->attitude, fit->attitude) / ldexp(1.0, 58);
    assert_true(fabs(n2 - 1.0) < 1e-8);
    int32_t top = 0;
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            assert_int_equal(fit->information[i][j], fit->information[j][i]);
            int32_t a =
                fit->information[i][j] < 0 ? -fit->information[i][j] : fit->information[i][j];
            top = a > top ? a : top;
        }
    }
    if (fit->iterations > 0) {
        assert_true(top >= (1 << 29) && top <= (1 << 30));
    }
    assert_true(fit->cost.m == 0 || (fit->cost.m >= (1 << 29) && fit->cost.m < (1 << 30)));
}

/* The diagnostic build counts every clamp of fixed_point.h's saturating helpers: on
 * plausible inputs there must be none. */
static uint32_t saturations(void)
{
#ifdef FX_COUNT_SATURATIONS
    return fx_saturations;
#else
    return 0;
#endif
}

static void report(const char *what, double worst, double bound, const char *unit)
{
    print_message("%-50s max %.3g %s (bound %.3g)\n", what, worst, unit, bound);
    assert_true(worst <= bound);
}

static void note(const char *what, double value, const char *unit)
{
    print_message("%-50s     %.3g %s\n", what, value, unit);
}

/* ---- tests ---- */

static void test_solver_from_float(void **state)
{
    (void)state;
    solvers_t s = default_solvers();
    double wg = (double)s.fl.gravity_weight, ww = (double)s.fl.wrist_weight;
    assert_true(fabs(s.ref.wg2 / (wg * wg) - 1.0) < 2e-9);
    assert_true(fabs(s.ref.ww2 / (ww * ww) - 1.0) < 2e-9);
    assert_true(fabs(s.ref.damping / (double)s.fl.damping - 1.0) < 2e-9);
    double tol = (double)s.fl.step_tolerance;
    assert_true(fabs(s.ref.tol_sq / (tol * tol) - 1.0) < 2e-9);
    assert_int_equal(s.fx.gravity, fx_from_double((double)s.fl.gravity_mps2, FX_ACCEL_FRAC));
    /* The default weights' magnitudes: wg^2 ~ 494, ww^2 = 2.5e7. */
    assert_true(fabs(s.ref.wg2 - 493.8) < 0.1);
    assert_true(fabs(s.ref.ww2 - 2.5e7) < 1.0);
}

/* One step, as the 1 kHz path runs it (max_iterations = 1), from starts 0.01-5 degrees
 * from the truth, and from 1e-6..1e-4 rad off the minimum itself (the tracking steps).
 * Both weightings: the estimator's (wrist block ~100x the gravity block) and the paper's
 * unweighted cost (gravity dominant ~300:1).
 *
 * The fixed step keeps A and b to 30 bits of their largest entry, so its error is bounded
 * by ~cond(A) 2^-31 of the step (the float build's by ~cond(A) 2^-24): measured as
 * e / (theta cond 2^-31 + 2^-30), theta the step angle, 2^-30 the quaternion's floor. */
static void test_one_step_against_float(void **state)
{
    (void)state;
    const int n = 20000;
    const char *names[2] = {"default weights", "unweighted"};
    /* Bounds: ~1.5x the measured worst over these seeds, rounded up. */
    const double b_far[2] = {1e-4, 2e-4}, b_near[2] = {4.5e-8, 1.3e-5}, b_scaled[2] = {16.0, 16.0};
    const double b_fx_fl[2] = {3.5e-3, 6.5e-3}, b_info[2] = {6e-9, 1e-8};
    const double b_info_fl[2] = {1.1e-6, 2.5e-6}, b_cost_far[2] = {2e-5, 3.6e-5};
    const double b_cost_near[2] = {3.5e-6, 1.2e-9};
    for (int config = 0; config < 2; config++) {
        solvers_t s = config == 0 ? default_solvers() : make_solvers(1.0, 1.0);
        test_rng_t rng = test_rng_seeded(7100 + (uint64_t)config);
        double fx_ref = 0.0, fl_ref = 0.0, fx_fl = 0.0, near_fx_ref = 0.0, near_fl_ref = 0.0;
        double scaled = 0.0, scaled_fl = 0.0, cond_max = 0.0;
        double info_fx_ref = 0.0, info_fl_ref = 0.0, info_fx_fl = 0.0, cost_far = 0.0,
               cost_near = 0.0;
        double step_min = 1.0, step_max = 0.0, near_step_max = 0.0;
        int fixed_closer = 0, cholesky_refused = 0;
        uint32_t saturated = saturations();
        for (int k = 0; k < n; k++) {
            case_t c = random_case(&rng, (double)s.fl.gravity_mps2, 0.05, 1e-4);
            bool near = k % 2 == 1;
            quat_d start;
            if (!near) {
                double angle = exp(uniform_d(&rng, log(0.01 * DEG), log(5.0 * DEG)));
                start = dq_offset(&rng, c.truth, angle);
            } else {
                ref_fit_t minimum = ref_gauss_newton(&s.ref, &c.ref, c.truth, 30);
                start = dq_offset(&rng, minimum.q, exp(uniform_d(&rng, log(1e-6), log(1e-4))));
            }
            fx_quat_t start_fx = fx_from_dq(start);
            quat_d start_d = dq_from_fx(start_fx);
            fx_attitude_fit_t fx = fx_attitude_gauss_newton(&s.fx, &c.fx, start_fx, 1);
            attitude_fit_t fl = attitude_gauss_newton(&s.fl, &c.fl, f_from_dq(start_d), 1);
            ref_fit_t ref = ref_gauss_newton(&s.ref, &c.ref, start_d, 1);
            assert_int_equal(fx.iterations, 1);
            assert_int_equal(fl.iterations, 1);
            check_fit_form(&fx);

            quat_d qx = dq_from_fx(fx.attitude), qf = dq_from_f(fl.attitude);
            double e_fx = dq_angle(qx, ref.q), e_fl = dq_angle(qf, ref.q);
            double step = dq_angle(start_d, ref.q);
            double cond = condition_number(ref.information);
            if (near) {
                near_fx_ref = fmax(near_fx_ref, e_fx);
                near_fl_ref = fmax(near_fl_ref, e_fl);
                near_step_max = fmax(near_step_max, step);
            } else {
                fx_ref = fmax(fx_ref, e_fx);
                fl_ref = fmax(fl_ref, e_fl);
            }
            fx_fl = fmax(fx_fl, dq_angle(qx, qf));
            fixed_closer += e_fx <= e_fl ? 1 : 0;
            scaled = fmax(scaled, e_fx / (step * cond * ldexp(1.0, -31) + ldexp(1.0, -30)));
            scaled_fl = fmax(scaled_fl, e_fl / (step * cond * ldexp(1.0, -24) + ldexp(1.0, -23)));
            cond_max = fmax(cond_max, cond);
            step_min = fmin(step_min, step);
            step_max = fmax(step_max, step);

            double ix[3][3], iflt[3][3];
            fx_information(&fx, ix);
            for (int i = 0; i < 3; i++) {
                for (int j = 0; j < 3; j++) {
                    iflt[i][j] = (double)fl.information[i][j];
                }
            }
            info_fx_ref = fmax(info_fx_ref, matrix_error(ix, ref.information));
            info_fl_ref = fmax(info_fl_ref, matrix_error(iflt, ref.information));
            info_fx_fl = fmax(info_fx_fl, matrix_error(ix, iflt));
            /* The cost at the attitude the fixed step reached: relative where the start was
             * far, absolute near the minimum (costs there are 0.01 .. 5, and the Q1.30
             * rotation matrix's rounding moves the wrist residual by ~5e-10 m, ~1e-6). */
            double exact = ref_cost(&s.ref, &c.ref, qx),
                   cost_error = fabs(fx_scaled_to_double(fx.cost) - exact);
            if (near) {
                cost_near = fmax(cost_near, cost_error);
            } else {
                cost_far = fmax(cost_far, cost_error / exact);
            }

            /* The information is fx_cholesky's input as it stands. */
            int32_t a[FX_SOLVE_MAX][FX_SOLVE_MAX] = {{0}}, l[FX_SOLVE_MAX][FX_SOLVE_MAX];
            fx_scaled_t inv_pivot[FX_SOLVE_MAX];
            int l_exp;
            for (int i = 0; i < 3; i++) {
                for (int j = 0; j < 3; j++) {
                    a[i][j] = fx.information[i][j];
                }
            }
            if (!fx_cholesky(3, (const int32_t(*)[FX_SOLVE_MAX])a, fx.information_exp, l, inv_pivot,
                             &l_exp)) {
                cholesky_refused++;
            }
        }
        print_message("one step, %s, %d cases (cond(J^T W J) up to %.3g):\n", names[config], n,
                      cond_max);
        note("  step angles 0.01-5 deg starts, smallest", step_min, "rad");
        note("  step angles 0.01-5 deg starts, largest", step_max, "rad");
        note("  step angles off the minimum, largest", near_step_max, "rad");
        report("  fixed vs double, 0.01-5 deg starts", fx_ref, b_far[config], "rad");
        note("  float vs double, 0.01-5 deg starts", fl_ref, "rad");
        report("  fixed vs double, 1e-6..1e-4 off the minimum", near_fx_ref, b_near[config], "rad");
        note("  float vs double, 1e-6..1e-4 off the minimum", near_fl_ref, "rad");
        report("  fixed vs double / (step cond 2^-31 + 2^-30)", scaled, b_scaled[config], "");
        note("  float vs double / (step cond 2^-24 + 2^-23)", scaled_fl, "");
        note("  cases where fixed is nearer double than float", 100.0 * fixed_closer / n, "%");
        report("  fixed vs float", fx_fl, b_fx_fl[config], "rad");
        report("  information fixed vs double (of largest entry)", info_fx_ref, b_info[config], "");
        note("  information float vs double (of largest entry)", info_fl_ref, "");
        report("  information fixed vs float (of largest entry)", info_fx_fl, b_info_fl[config],
               "");
        report("  cost fixed vs double, 0.01-5 deg starts (relative)", cost_far, b_cost_far[config],
               "");
        report("  cost fixed vs double, off the minimum (absolute)", cost_near, b_cost_near[config],
               "");
        assert_int_equal(cholesky_refused, 0);
        assert_int_equal(saturations(), saturated);
    }
}

/* The 12-start global fit of the first sample, 30 iterations per start (gn_initial_iterations):
 * the same minimum as the float build and the double twin. Its distance to the truth is the
 * noise's (up to ~0.04 rad where the swivel is barely observed), so it is asserted equal to
 * the double fit's rather than bounded. Then, from there, ten more steps with a zero
 * tolerance on both fixed and double: the fixed point of the fixed iteration against the
 * double minimum, the arithmetic's floor without the tolerance's. */
static void test_global_fit_against_float(void **state)
{
    (void)state;
    const int n = 400;
    solvers_t s = default_solvers();
    estimator_config_t config;
    estimator_config_default(&config);
    uint32_t iterations = config.gn_initial_iterations;
    fx_attitude_solver_t polish = s.fx;
    polish.step_tolerance_sq = fx_scaled_from_double(0.0);
    ref_solver_t polish_ref = s.ref;
    polish_ref.tol_sq = 0.0;
    test_rng_t rng = test_rng_seeded(7200);
    double fx_truth = 0.0, fl_truth = 0.0, fx_ref = 0.0, fl_ref = 0.0, fx_fl = 0.0, floor_ = 0.0;
    double truth_vs_ref = 0.0, cost_fx_ref = 0.0, cost_fx_fl = 0.0, cost_min = 1e30;
    int not_converged = 0;
    uint32_t fx_iterations = 0, fl_iterations = 0, saturated = saturations();
    for (int k = 0; k < n; k++) {
        case_t c = random_case(&rng, (double)s.fl.gravity_mps2, 0.05, 1e-4);
        fx_attitude_fit_t fx = fx_attitude_global_fit(&s.fx, &c.fx, iterations);
        attitude_fit_t fl = attitude_global_fit(&s.fl, &c.fl, iterations);
        ref_fit_t ref = ref_global_fit(&s.ref, &c.ref, iterations);
        check_fit_form(&fx);
        not_converged += fx.converged ? 0 : 1;
        fx_iterations = fx.iterations > fx_iterations ? fx.iterations : fx_iterations;
        fl_iterations = fl.iterations > fl_iterations ? fl.iterations : fl_iterations;
        quat_d qx = dq_from_fx(fx.attitude), qf = dq_from_f(fl.attitude);
        fx_truth = fmax(fx_truth, dq_angle(qx, c.truth));
        fl_truth = fmax(fl_truth, dq_angle(qf, c.truth));
        truth_vs_ref = fmax(truth_vs_ref, fabs(dq_angle(qx, c.truth) - dq_angle(ref.q, c.truth)));
        fx_ref = fmax(fx_ref, dq_angle(qx, ref.q));
        fl_ref = fmax(fl_ref, dq_angle(qf, ref.q));
        fx_fl = fmax(fx_fl, dq_angle(qx, qf));
        fx_attitude_fit_t fx_polished = fx_attitude_gauss_newton(&polish, &c.fx, fx.attitude, 10);
        ref_fit_t ref_polished = ref_gauss_newton(&polish_ref, &c.ref, ref.q, 10);
        floor_ = fmax(floor_, dq_angle(dq_from_fx(fx_polished.attitude), ref_polished.q));
        /* Costs at the minimum are ~0.05 .. 5: absolute differences. */
        double cost = fx_scaled_to_double(fx.cost);
        cost_fx_ref = fmax(cost_fx_ref, fabs(cost - ref_cost(&s.ref, &c.ref, qx)));
        cost_fx_fl = fmax(cost_fx_fl, fabs(cost - (double)fl.cost));
        cost_min = fmin(cost_min, ref.cost);
        /* The reported cost is the cost function's at the reported attitude, bit for bit. */
        fx_scaled_t again = fx_attitude_cost(&s.fx, &c.fx, fx.attitude);
        assert_int_equal(again.m, fx.cost.m);
        assert_int_equal(again.e, fx.cost.e);
    }
    print_message("global fit, default weights, %d cases, %u iterations per start (fixed took "
                  "up to %u, float %u):\n",
                  n, (unsigned)iterations, (unsigned)fx_iterations, (unsigned)fl_iterations);
    note("  fixed vs truth (the noise's)", fx_truth, "rad");
    note("  float vs truth (the noise's)", fl_truth, "rad");
    report("  |fixed vs truth - double vs truth|", truth_vs_ref, 6e-8, "rad");
    report("  fixed vs double (both to tolerance 1e-6)", fx_ref, 6e-8, "rad");
    note("  float vs double", fl_ref, "rad");
    report("  fixed vs float (same minimum)", fx_fl, 1e-6, "rad");
    report("  fixed vs double, polished (tolerance 0)", floor_, 8e-9, "rad");
    report("  cost fixed vs double at its attitude (absolute)", cost_fx_ref, 2e-6, "");
    report("  cost fixed vs float (absolute)", cost_fx_fl, 1.2e-3, "");
    note("  smallest cost at a minimum", cost_min, "");
    assert_int_equal(not_converged, 0);
    assert_int_equal(saturations(), saturated);
}

/* fx_attitude_cost at arbitrary attitudes (residuals up to 2 g and 1.1 m) and at the
 * minimum (residuals at the noise), against the double cost at the same quaternion. */
static void test_cost(void **state)
{
    (void)state;
    solvers_t s = default_solvers();
    test_rng_t rng = test_rng_seeded(7300);
    double anywhere = 0.0, at_minimum = 0.0, fl_anywhere = 0.0, fl_minimum = 0.0, cover = 0.0;
    for (int k = 0; k < 5000; k++) {
        case_t c = random_case(&rng, (double)s.fl.gravity_mps2, 0.05, 1e-4);
        for (int where = 0; where < 2; where++) {
            quat_d q = where == 0 ? quat_d_normalise(dq_from_f(test_random_quat(&rng)))
                                  : ref_gauss_newton(&s.ref, &c.ref, c.truth, 30).q;
            fx_quat_t qx = fx_from_dq(q);
            double exact = ref_cost(&s.ref, &c.ref, dq_from_fx(qx));
            double got = fx_scaled_to_double(fx_attitude_cost(&s.fx, &c.fx, qx));
            double e = fabs(got - exact) / exact;
            double ef = fabs((double)attitude_cost(&s.fl, &c.fl, f_from_dq(q)) -
                             ref_cost(&s.ref, &c.ref, q)) /
                        exact;
            if (where == 0) {
                anywhere = fmax(anywhere, e);
                fl_anywhere = fmax(fl_anywhere, ef);
            } else {
                at_minimum = fmax(at_minimum, e);
                fl_minimum = fmax(fl_minimum, ef);
            }
            /* The double cover: -q is the same rotation. */
            fx_quat_t neg = {-qx.w, -qx.x, -qx.y, -qx.z};
            fx_scaled_t a = fx_attitude_cost(&s.fx, &c.fx, neg),
                        b = fx_attitude_cost(&s.fx, &c.fx, qx);
            cover = fmax(cover, fabs(fx_scaled_to_double(a) - fx_scaled_to_double(b)) / exact);
        }
    }
    /* A non-unit quaternion is normalised first. */
    case_t c = random_case(&rng, 9.81, 0.05, 1e-4);
    fx_quat_t q = fx_from_dq(quat_d_normalise((quat_d){0.2, 0.4, -0.6, 0.5}));
    fx_quat_t big = {q.w + q.w / 2, q.x + q.x / 2, q.y + q.y / 2, q.z + q.z / 2};
    double unit = fx_scaled_to_double(fx_attitude_cost(&s.fx, &c.fx, q));
    assert_true(fabs(fx_scaled_to_double(fx_attitude_cost(&s.fx, &c.fx, big)) - unit) <
                1e-6 * unit);
    print_message("cost, default weights, 5000 cases:\n");
    report("  fixed vs double, any attitude (relative)", anywhere, 1e-8, "");
    note("  float vs double, any attitude (relative)", fl_anywhere, "");
    report("  fixed vs double, at the minimum (relative)", at_minimum, 1.4e-5, "");
    note("  float vs double, at the minimum (relative)", fl_minimum, "");
    report("  q against -q (relative)", cover, 0.0, "");
}

/* The inputs that make the normal equations singular or empty: no crash, no wrap (the
 * sanitizer build traps signed overflow), a unit attitude and a symmetric information. */
static void test_degenerate_inputs(void **state)
{
    (void)state;
    solvers_t s = default_solvers();
    test_rng_t rng = test_rng_seeded(7400);
    double axis_worst = 0.0;
    for (int k = 0; k < 200; k++) {
        /* Zero gravity and the wrist on the upper-arm axis (full extension): the rotation
         * about the axis is observed by nothing, only the damping holds it. */
        quat_d truth = quat_d_normalise(dq_from_f(test_random_quat(&rng)));
        double u[3] = {0.0, 0.0, -(LU + LF)}, g[3] = {0.0, 0.0, 0.0}, w[3], r[3][3];
        dq_matrix(truth, r);
        for (int i = 0; i < 3; i++) {
            w[i] = r[i][2] * u[2];
        }
        case_t c = case_from(truth, g, w, u);
        quat_d start = dq_offset(&rng, truth, uniform_d(&rng, 0.0, 60.0 * DEG));
        fx_attitude_fit_t one = fx_attitude_gauss_newton(&s.fx, &c.fx, fx_from_dq(start), 1);
        fx_attitude_fit_t fit = fx_attitude_global_fit(&s.fx, &c.fx, 30);
        check_fit_form(&one);
        check_fit_form(&fit);
        assert_int_equal(one.iterations, 1);
        /* The observable part is fitted: the upper-arm axis points at the wrist. */
        double rf[3][3];
        dq_matrix(dq_from_fx(fit.attitude), rf);
        const double axis[3] = {rf[0][2], rf[1][2], rf[2][2]}, down[3] = {-w[0], -w[1], -w[2]};
        double e[3];
        cross_d(axis, down, e);
        double axis_error = atan2(sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]),
                                  axis[0] * down[0] + axis[1] * down[1] + axis[2] * down[2]);
        axis_worst = fmax(axis_worst, axis_error);
    }
    /* Of it, 1.3e-8 is the Q4.27 rounding of the 0.57 m wrist itself. */
    report("zero gravity, wrist on the axis: axis to wrist", axis_worst, 3e-8, "rad");

    /* Everything zero: the gradient vanishes, the first step is zero, converged at start. */
    fx_attitude_measurement_t zero = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
    fx_quat_t start = fx_from_dq(quat_d_normalise((quat_d){0.3, -0.5, 0.1, 0.8}));
    fx_attitude_fit_t fit = fx_attitude_gauss_newton(&s.fx, &zero, start, 5);
    check_fit_form(&fit);
    assert_true(fit.converged);
    assert_int_equal(fit.iterations, 1);
    fx_quat_t normalised = fx_quat_normalise(start);
    assert_memory_equal(&fit.attitude, &normalised, sizeof normalised);
    fit = fx_attitude_global_fit(&s.fx, &zero, 30);
    check_fit_form(&fit);

    /* Zero weights: J^T W J = 0, the solve refuses as the float's does, nothing moves. */
    fx_attitude_solver_t none = s.fx;
    none.gravity_weight_sq = fx_scaled_from_double(0.0);
    none.wrist_weight_sq = fx_scaled_from_double(0.0);
    attitude_solver_t none_fl = s.fl;
    none_fl.gravity_weight = 0.0f;
    none_fl.wrist_weight = 0.0f;
    case_t c = random_case(&rng, 9.81, 0.05, 1e-4);
    fit = fx_attitude_gauss_newton(&none, &c.fx, start, 5);
    attitude_fit_t fl = attitude_gauss_newton(&none_fl, &c.fl, f_from_dq(dq_from_fx(start)), 5);
    assert_int_equal(fit.iterations, fl.iterations);
    assert_int_equal(fit.iterations, 0);
    assert_false(fit.converged);
    assert_memory_equal(&fit.attitude, &normalised, sizeof normalised);
    assert_int_equal(fit.cost.m, 0);
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            assert_int_equal(fit.information[i][j], 0);
        }
    }

    /* No iterations asked: the normalised start and its cost; a zero start is the identity. */
    fit = fx_attitude_gauss_newton(&s.fx, &c.fx, start, 0);
    assert_int_equal(fit.iterations, 0);
    assert_false(fit.converged);
    assert_memory_equal(&fit.attitude, &normalised, sizeof normalised);
    fx_scaled_t cost = fx_attitude_cost(&s.fx, &c.fx, start);
    assert_memory_equal(&fit.cost, &cost, sizeof cost);
    fit = fx_attitude_gauss_newton(&s.fx, &c.fx, (fx_quat_t){0, 0, 0, 0}, 1);
    check_fit_form(&fit);
    assert_int_equal(fit.iterations, 1);

    /* A non-unit start is normalised first, as the float build's. */
    fx_quat_t half = {start.w / 2, start.x / 2, start.y / 2, start.z / 2};
    fx_attitude_fit_t a = fx_attitude_gauss_newton(&s.fx, &c.fx, start, 2);
    fx_attitude_fit_t b = fx_attitude_gauss_newton(&s.fx, &c.fx, half, 2);
    assert_true(dq_angle(dq_from_fx(a.attitude), dq_from_fx(b.attitude)) < 5e-8);
}

static int32_t random_int32(test_rng_t *rng)
{
    uint32_t hi = (uint32_t)(test_uniform(rng, 0.0f, 1.0f) * 65536.0f);
    uint32_t lo = (uint32_t)(test_uniform(rng, 0.0f, 1.0f) * 65536.0f);
    return (int32_t)((hi << 16) ^ lo);
}

/* Any int32 value, biased toward the edges: zero, +-1, INT32_MIN/MAX and small shifts. */
static int32_t edge_int32(test_rng_t *rng)
{
    switch ((int)test_uniform(rng, 0.0f, 8.0f)) {
        case 0:
            return 0;
        case 1:
            return INT32_MAX;
        case 2:
            return INT32_MIN;
        case 3:
            return test_uniform(rng, 0.0f, 1.0f) < 0.5f ? 1 : -1;
        case 4:
            return random_int32(rng) >> (int)test_uniform(rng, 0.0f, 31.0f);
        default:
            return random_int32(rng);
    }
}

/* Raw inputs anywhere in int32 and solver scalars over +-60 octaves (negative damping and
 * gravity included): the sanitizer build aborts on any signed overflow or shift out of
 * range, so passing is the no-wrap check. */
static void test_any_input_no_wrap(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(7500);
    solvers_t base = default_solvers();
    for (int k = 0; k < 20000; k++) {
        fx_attitude_measurement_t m = {
            {edge_int32(&rng), edge_int32(&rng), edge_int32(&rng)},
            {edge_int32(&rng), edge_int32(&rng), edge_int32(&rng)},
            {edge_int32(&rng), edge_int32(&rng), edge_int32(&rng)},
        };
        fx_attitude_solver_t s = base.fx;
        if (k % 2) {
            s.gravity_weight_sq =
                fx_scaled_from_double(ldexp(1.0, (int)test_uniform(&rng, -60.0f, 60.0f)));
            s.wrist_weight_sq =
                fx_scaled_from_double(ldexp(1.0, (int)test_uniform(&rng, -60.0f, 60.0f)));
            double damping = ldexp(1.0, (int)test_uniform(&rng, -60.0f, 60.0f));
            s.damping = fx_scaled_from_double(k % 10 == 1 ? -damping : k % 10 == 3 ? 0.0 : damping);
            s.gravity = edge_int32(&rng);
        }
        fx_quat_t start = {edge_int32(&rng), edge_int32(&rng), edge_int32(&rng), edge_int32(&rng)};
        fx_attitude_fit_t fit = fx_attitude_gauss_newton(&s, &m, start, 4);
        double n2 = (double)fx_quat_dot(fit.attitude, fit.attitude) / ldexp(1.0, 58);
        assert_true(fabs(n2 - 1.0) < 1e-8);
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                assert_int_equal(fit.information[i][j], fit.information[j][i]);
            }
        }
        if (k % 100 == 0) {
            fit = fx_attitude_global_fit(&s, &m, 5);
            n2 = (double)fx_quat_dot(fit.attitude, fit.attitude) / ldexp(1.0, 58);
            assert_true(fabs(n2 - 1.0) < 1e-8);
        }
        (void)fx_attitude_cost(&s, &m, start);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_solver_from_float),
        cmocka_unit_test(test_one_step_against_float),
        cmocka_unit_test(test_global_fit_against_float),
        cmocka_unit_test(test_cost),
        cmocka_unit_test(test_degenerate_inputs),
        cmocka_unit_test(test_any_input_no_wrap),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
