/* Upper-arm attitude by Gauss-Newton (eqs 18-32, docs/method.md).
 *
 * Measurements are exact: g = R^T [0, 0, 9.81] (upper-arm axes), w = R w0' (base) with w0'
 * from the elbow angle. Attitude errors are quat_angle_between, whose float floor is a few
 * 1e-7 rad (a few ulp of values ~1 in the relative quaternion). */
#include "test_support.h"

#include <math.h>

#include "armpose/arm_kinematics.h"
#include "armpose/attitude_gauss_newton.h"

#define G 9.81f
#define LU 0.30f
#define LF 0.27f
#define DEG (3.14159265358979323846f / 180.0f)

/* The estimator's default weighting (1/sigma: 0.05 m/s^2, 1 mm) and the paper's unweighted
 * cost, where the gravity rows dominate ~400:1 (docs/method.md). */
static const attitude_solver_t WEIGHTED = {1.0f / 0.05f, 1.0f / 1e-3f, 1e-6f, 1e-6f, G};
static const attitude_solver_t UNWEIGHTED = {1.0f, 1.0f, 1e-6f, 1e-6f, G};

static attitude_measurement_t exact_measurement(quat_t truth, float theta4)
{
    attitude_measurement_t m;
    m.wrist_upper_arm = arm_wrist_in_upper_arm(sinf(theta4), LU, LF);
    m.gravity = quat_rotate_inverse(truth, (vec3_t){0.0f, 0.0f, G});
    m.wrist = quat_rotate(truth, m.wrist_upper_arm);
    return m;
}

/* Angle between the wrist and the vertical through the shoulder, in [0, pi/2]. */
static float wrist_tilt(const attitude_measurement_t *m)
{
    return acosf(fminf(1.0f, fabsf(m->wrist.z) / vec3_norm(m->wrist)));
}

/* A random attitude and elbow angle whose wrist is at least min_tilt from the vertical:
 * there the swivel about the vertical is well observed and J^T J well conditioned. */
static attitude_measurement_t random_case(test_rng_t *rng, float min_tilt, quat_t *truth)
{
    for (;;) {
        *truth = test_random_quat(rng);
        attitude_measurement_t m = exact_measurement(*truth, test_uniform(rng, -1.0f, 1.5f));
        if (wrist_tilt(&m) >= min_tilt) {
            return m;
        }
    }
}

/* truth turned by angle about a random axis. */
static quat_t offset(test_rng_t *rng, quat_t truth, float angle)
{
    return quat_multiply(truth, test_quat_axis_angle(test_random_unit_vec3(rng), (double)angle));
}

static void test_cost_definition(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(601);
    for (int n = 0; n < 200; n++) {
        quat_t truth = test_random_quat(&rng);
        attitude_measurement_t m = exact_measurement(truth, test_uniform(&rng, -1.0f, 1.5f));
        /* Zero at the truth: residuals are a few ulp of 9.81 and of 0.57 m, so the weighted
         * cost is ~ 1/2 (20 * 3 * 1e-6)^2 + 1/2 (1000 * 3 * 1e-7)^2 ~ 1e-7. */
        assert_true(attitude_cost(&WEIGHTED, &m, truth) < 1e-6f);
        /* Elsewhere it is 1/2 (wg^2 |g - R^T g0|^2 + ww^2 |w - R w0'|^2), here in double. */
        quat_t q = test_random_quat(&rng);
        vec3_t gh = quat_rotate_inverse(q, (vec3_t){0.0f, 0.0f, G});
        vec3_t wh = quat_rotate(q, m.wrist_upper_arm);
        double dg[3] = {(double)m.gravity.x - (double)gh.x, (double)m.gravity.y - (double)gh.y,
                        (double)m.gravity.z - (double)gh.z};
        double dw[3] = {(double)m.wrist.x - (double)wh.x, (double)m.wrist.y - (double)wh.y,
                        (double)m.wrist.z - (double)wh.z};
        double wg = (double)WEIGHTED.gravity_weight, ww = (double)WEIGHTED.wrist_weight;
        double expected = 0.5 * (wg * wg * (dg[0] * dg[0] + dg[1] * dg[1] + dg[2] * dg[2]) +
                                 ww * ww * (dw[0] * dw[0] + dw[1] * dw[1] + dw[2] * dw[2]));
        /* Residuals of ~10 m/s^2 and ~0.5 m carrying a few ulp each (the module's wrist residual
         * is formed in upper-arm axes): relative 1e-5 covers their squares. */
        float cost = attitude_cost(&WEIGHTED, &m, q);
        assert_near(cost, (float)expected, 1e-5f * (float)expected + 1e-6f);
        /* Invariant under the double cover. */
        assert_near(attitude_cost(&WEIGHTED, &m, (quat_t){-q.w, -q.x, -q.y, -q.z}), cost,
                    1e-6f * cost);
    }
}

static void test_converges_from_10_to_30_degrees(void **state)
{
    (void)state;
    /* Any geometry, including wrists close to the vertical, where the first step may even
     * overshoot (the swivel is weakly observed, docs/method.md). Measured worst: 7 iterations
     * weighted, 11 unweighted (3000 seeds). */
    test_rng_t rng = test_rng_seeded(602);
    for (int n = 0; n < 300; n++) {
        quat_t truth = test_random_quat(&rng);
        attitude_measurement_t m = exact_measurement(truth, test_uniform(&rng, -1.0f, 1.5f));
        quat_t start = offset(&rng, truth, test_uniform(&rng, 10.0f * DEG, 30.0f * DEG));
        const attitude_solver_t *solver = n % 2 ? &WEIGHTED : &UNWEIGHTED;
        attitude_fit_t fit = attitude_gauss_newton(solver, &m, start, 30);
        assert_true(fit.converged);
        assert_true(fit.iterations <= 15);
        assert_near(quat_angle_between(fit.attitude, truth), 0.0f, 1e-5f);
        assert_near(quat_norm(fit.attitude), 1.0f, 3.6e-7f);
        assert_near(fit.cost, attitude_cost(solver, &m, fit.attitude), 1e-6f);
    }
}

static void test_iteration_limit_is_respected(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(610);
    quat_t truth = test_random_quat(&rng);
    attitude_measurement_t m = exact_measurement(truth, 0.3f);
    quat_t start = offset(&rng, truth, 0.5f);
    attitude_fit_t none = attitude_gauss_newton(&WEIGHTED, &m, start, 0);
    assert_int_equal(none.iterations, 0);
    assert_false(none.converged);
    assert_quat_near(none.attitude, quat_normalise(start), 0.0f);
    attitude_fit_t two = attitude_gauss_newton(&WEIGHTED, &m, start, 2);
    assert_int_equal(two.iterations, 2);
    assert_false(two.converged);
    /* A non-unit start is normalised first. */
    quat_t big = {3.0f * start.w, 3.0f * start.x, 3.0f * start.y, 3.0f * start.z};
    assert_same_rotation(attitude_gauss_newton(&WEIGHTED, &m, big, 2).attitude, two.attitude,
                         1e-6f);
}

static void test_quadratic_convergence(void **state)
{
    (void)state;
    /* One step at a time (the solver keeps no state between calls). With zero residual and
     * the exact Jacobian, Gauss-Newton converges quadratically: e_{k+1} <= C e_k^2. A linearly
     * convergent method with rate r would instead give e_{k+1} / e_k^2 = r / e_k, which grows
     * without bound as e_k falls (r / 1e-3 = 100 already for r = 0.1), so a bounded ratio over
     * e_k from ~0.5 down to 1e-3 shows the order. Below e_k = 1e-3 the next error approaches the
     * float floor (~3e-7) and the ratio says nothing.
     * C grows with the conditioning of J^T J, which degrades as the wrist nears the vertical
     * (docs/method.md; measured worst C: 9 weighted, 209 unweighted over all geometries), so the
     * bound is asserted for wrists at least 30 degrees from the vertical: measured worst C 2.35
     * weighted, 5.1 unweighted (3000 seeds); the bounds leave a factor 3. */
    test_rng_t rng = test_rng_seeded(603);
    double worst[2] = {0.0, 0.0};
    const double bound[2] = {7.0, 15.0};
    for (int n = 0; n < 300; n++) {
        quat_t truth;
        attitude_measurement_t m = random_case(&rng, 30.0f * DEG, &truth);
        quat_t start = offset(&rng, truth, test_uniform(&rng, 10.0f * DEG, 30.0f * DEG));
        for (int w = 0; w < 2; w++) {
            const attitude_solver_t *solver = w == 0 ? &WEIGHTED : &UNWEIGHTED;
            quat_t q = start;
            double e = (double)quat_angle_between(q, truth);
            for (int k = 0; k < 6; k++) {
                attitude_fit_t fit = attitude_gauss_newton(solver, &m, q, 1);
                assert_int_equal(fit.iterations, 1);
                double next = (double)quat_angle_between(fit.attitude, truth);
                if (e > 1e-3) {
                    double ratio = next / (e * e);
                    worst[w] = fmax(worst[w], ratio);
                    if (!(ratio <= bound[w])) {
                        print_error("seed %d %s step %d: %.3g -> %.3g, ratio %.3g > %.3g\n", n,
                                    w == 0 ? "weighted" : "unweighted", k, e, next, ratio,
                                    bound[w]);
                        fail();
                    }
                }
                q = fit.attitude;
                e = next;
            }
            /* Six steps from up to 30 degrees: at the float floor. */
            assert_true(e < 2e-6);
        }
    }
    print_message("worst e_{k+1}/e_k^2: weighted %.3g, unweighted %.3g\n", worst[0], worst[1]);
}

static void test_error_sequence_from_0_2_rad(void **state)
{
    (void)state;
    /* 0.2 rad -> < 0.06 -> < 2e-3 -> < 1e-5 -> float floor, wrists at least 30 degrees from
     * the vertical (measured worst over 3000 seeds: 0.044, 4.2e-4, 5.7e-7). */
    test_rng_t rng = test_rng_seeded(604);
    for (int n = 0; n < 200; n++) {
        quat_t truth;
        attitude_measurement_t m = random_case(&rng, 30.0f * DEG, &truth);
        quat_t q = offset(&rng, truth, 0.2f);
        const float limits[4] = {0.06f, 2e-3f, 1e-5f, 2e-6f};
        for (int k = 0; k < 4; k++) {
            q = attitude_gauss_newton(&WEIGHTED, &m, q, 1).attitude;
            float e = quat_angle_between(q, truth);
            if (!(e < limits[k])) {
                print_error("seed %d step %d: error %.3g >= %.3g\n", n, k + 1, (double)e,
                            (double)limits[k]);
                fail();
            }
        }
    }
}

/* Solves a x = b (3x3) by Cramer's rule in double. */
static void solve3_double(double a[3][3], const double b[3], double x[3])
{
    double det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
                 a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
                 a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
    for (int c = 0; c < 3; c++) {
        double m[3][3];
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                m[i][j] = j == c ? b[i] : a[i][j];
            }
        }
        x[c] = (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) -
                m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])) /
               det;
    }
}

static double cost_at(const attitude_solver_t *solver, const attitude_measurement_t *m, quat_t q,
                      const double v[3])
{
    quat_t increment = {1.0f, (float)v[0], (float)v[1], (float)v[2]};
    return (double)attitude_cost(solver, m, quat_normalise(quat_multiply(q, increment)));
}

/* Checks one undamped step from truth turned by angle against the Newton step
 * -(FD Hessian)^-1 (FD gradient) of c(v) = attitude_cost(Q * [1 v]) at v = 0. */
static double step_mismatch(test_rng_t *rng, float angle)
{
    attitude_solver_t solver = WEIGHTED;
    solver.damping = 0.0f;
    solver.step_tolerance = 0.0f;
    quat_t truth;
    attitude_measurement_t m = random_case(rng, 30.0f * DEG, &truth);
    quat_t q = offset(rng, truth, angle);

    /* Central differences with h = 3e-3 in the Gibbs vector (6e-3 rad). The cost is a
     * quadratic of curvature up to H ~ 1e6 near v* plus terms varying on a scale of ~1 rad:
     * truncation ~h^2 ~ 1e-5 relative. The float cost carries a relative ~1e-4 (its residuals,
     * ~1e-3 m out of 0.5 m, lose digits to cancellation): with costs ~5 that is 5e-4, over
     * h^2 = 9e-6 some 50 against the weakest curvature ~1e4, 0.5%; measured worst step
     * mismatch at 2e-3 rad: 0.18% (h = 1e-3 measured 0.25%, h = 1e-2 0.26%). */
    const double h = 3e-3;
    double gradient[3], hessian[3][3];
    double zero[3] = {0.0, 0.0, 0.0};
    double c0 = cost_at(&solver, &m, q, zero);
    for (int i = 0; i < 3; i++) {
        double vp[3] = {0.0, 0.0, 0.0}, vm[3] = {0.0, 0.0, 0.0};
        vp[i] = h;
        vm[i] = -h;
        double cp = cost_at(&solver, &m, q, vp), cm = cost_at(&solver, &m, q, vm);
        gradient[i] = (cp - cm) / (2.0 * h);
        hessian[i][i] = (cp - 2.0 * c0 + cm) / (h * h);
        for (int j = 0; j < i; j++) {
            double pp[3] = {0, 0, 0}, pm[3] = {0, 0, 0}, mp[3] = {0, 0, 0}, mm[3] = {0, 0, 0};
            pp[i] = h, pp[j] = h;
            pm[i] = h, pm[j] = -h;
            mp[i] = -h, mp[j] = h;
            mm[i] = -h, mm[j] = -h;
            hessian[i][j] = (cost_at(&solver, &m, q, pp) - cost_at(&solver, &m, q, pm) -
                             cost_at(&solver, &m, q, mp) + cost_at(&solver, &m, q, mm)) /
                            (4.0 * h * h);
            hessian[j][i] = hessian[i][j];
        }
    }
    double newton[3];
    solve3_double(hessian, gradient, newton);
    for (int i = 0; i < 3; i++) {
        newton[i] = -newton[i];
    }

    attitude_fit_t fit = attitude_gauss_newton(&solver, &m, q, 1);
    assert_int_equal(fit.iterations, 1);
    /* The step taken: Q+ = normalise(Q * [1 v]), so v = vec(Q* Q+) / scalar(Q* Q+). */
    quat_t d = quat_multiply(quat_conjugate(q), fit.attitude);
    double step[3] = {(double)d.x / (double)d.w, (double)d.y / (double)d.w,
                      (double)d.z / (double)d.w};
    double diff = 0.0, norm = 0.0;
    for (int i = 0; i < 3; i++) {
        diff += (step[i] - newton[i]) * (step[i] - newton[i]);
        norm += newton[i] * newton[i];
    }
    /* Also the step is downhill: v . gradient < 0. */
    assert_true(step[0] * gradient[0] + step[1] * gradient[1] + step[2] * gradient[2] < 0.0);
    return sqrt(diff / norm);
}

static void test_step_is_newton_step_of_the_cost(void **state)
{
    (void)state;
    /* Gauss-Newton drops the residual-curvature terms of the Hessian, which are O(residual),
     * i.e. O(angle) relative to J^T J with exact data: the GN and Newton steps agree to
     * ~angle relative (measured: 0.9 angle at worst, 300 seeds). At 2e-3 rad the float
     * extraction of the step (a few ulp of values ~1 in Q* Q+, against |v| ~ 1e-3) and the FD
     * noise add ~1e-3. Assert 3 * angle + 1e-3. A sign error, a missing factor 2 or a wrong
     * frame in J or J^T r would be off by O(1). Wrists at least 30 degrees from the vertical:
     * nearer to it the weak swivel curvature magnifies both effects (1.57 at 5e-2 rad). */
    test_rng_t rng = test_rng_seeded(605);
    const float angles[] = {2e-3f, 1e-2f, 5e-2f};
    for (int a = 0; a < 3; a++) {
        double worst = 0.0;
        for (int n = 0; n < 50; n++) {
            double mismatch = step_mismatch(&rng, angles[a]);
            worst = fmax(worst, mismatch);
            assert_true(mismatch < 3.0 * (double)angles[a] + 1e-3);
        }
        print_message("offset %.0e rad: worst relative GN vs FD Newton step %.3g\n",
                      (double)angles[a], worst);
    }
}

static void test_printed_gravity_sign_lands_180_degrees_off(void **state)
{
    (void)state;
    /* Erratum (docs/method.md): with the printed g0 = [0, 0, -g] the global fit lands ~180
     * degrees from the truth (measured 179-180 degrees over these seeds, both weightings); with
     * +g it finds the truth to the float floor. */
    test_rng_t rng = test_rng_seeded(606);
    for (int n = 0; n < 100; n++) {
        quat_t truth = test_random_quat(&rng);
        attitude_measurement_t m = exact_measurement(truth, test_uniform(&rng, -1.0f, 1.5f));
        for (int w = 0; w < 2; w++) {
            attitude_solver_t printed = w == 0 ? WEIGHTED : UNWEIGHTED;
            printed.gravity_mps2 = -G;
            attitude_fit_t wrong = attitude_global_fit(&printed, &m, 30);
            assert_true(quat_angle_between(wrong.attitude, truth) > 175.0f * DEG);
            attitude_fit_t right = attitude_global_fit(w == 0 ? &WEIGHTED : &UNWEIGHTED, &m, 30);
            assert_true(quat_angle_between(right.attitude, truth) < 1e-4f);
        }
    }
}

static void test_global_fit_finds_truth(void **state)
{
    (void)state;
    /* From any true attitude (uniform on SO(3)) and elbow angle. Measured worst error over
     * these 1000 seeds: ~3e-6 rad (the float floor, amplified by the weaker wrist rows). */
    test_rng_t rng = test_rng_seeded(607);
    for (int n = 0; n < 1000; n++) {
        quat_t truth = test_random_quat(&rng);
        attitude_measurement_t m = exact_measurement(truth, test_uniform(&rng, -1.0f, 1.5f));
        const attitude_solver_t *solver = n % 2 ? &WEIGHTED : &UNWEIGHTED;
        attitude_fit_t fit = attitude_global_fit(solver, &m, 30);
        float error = quat_angle_between(fit.attitude, truth);
        if (!(error < 1e-5f)) {
            print_error("seed %d: error %.3g rad, cost %.3g, %u iterations\n", n, (double)error,
                        (double)fit.cost, (unsigned)fit.iterations);
            fail();
        }
        assert_true(fit.converged);
    }
}

static void test_singular_vertical_wrist_stays_finite(void **state)
{
    (void)state;
    /* Wrist on the vertical through the shoulder (docs/method.md): g and w are parallel, the
     * swivel about the vertical is unobservable and J^T J is singular. The damped solver must
     * return a finite unit quaternion that still fits both measurements (any swivel does). */
    test_rng_t rng = test_rng_seeded(608);
    for (int n = 0; n < 200; n++) {
        float theta4 = test_uniform(&rng, -1.0f, 1.5f);
        vec3_t w0 = arm_wrist_in_upper_arm(sinf(theta4), LU, LF);
        float len = vec3_norm(w0);
        /* The rotation taking w0' to straight down (or up), then any swivel about z. */
        vec3_t from = vec3_scale(w0, 1.0f / len);
        vec3_t to = {0.0f, 0.0f, n % 2 ? -1.0f : 1.0f};
        vec3_t axis = vec3_cross(from, to);
        float s = vec3_norm(axis);
        float angle = atan2f(s, vec3_dot(from, to));
        quat_t align = test_quat_axis_angle(vec3_scale(axis, 1.0f / s), (double)angle);
        quat_t swivel = test_quat_axis_angle((vec3_t){0.0f, 0.0f, 1.0f},
                                             (double)test_uniform(&rng, -3.0f, 3.0f));
        quat_t truth = quat_multiply(swivel, align);
        attitude_measurement_t m = exact_measurement(truth, theta4);
        /* Exactly vertical up to rounding. */
        assert_near(m.wrist.x, 0.0f, 1e-6f);
        assert_near(m.wrist.y, 0.0f, 1e-6f);

        quat_t start = n % 4 < 2 ? offset(&rng, truth, 0.3f) : truth;
        attitude_fit_t fit = attitude_gauss_newton(&WEIGHTED, &m, start, 30);
        assert_true(isfinite(fit.attitude.w) && isfinite(fit.attitude.x) &&
                    isfinite(fit.attitude.y) && isfinite(fit.attitude.z) && isfinite(fit.cost));
        assert_near(quat_norm(fit.attitude), 1.0f, 3.6e-7f);
        /* Both measurements reproduced (to ~1e-5 of 9.81 m/s^2 and 0.5 m: the damping of 1e-6
         * of the trace slows the last steps slightly). */
        assert_vec3_near(quat_rotate_inverse(fit.attitude, (vec3_t){0.0f, 0.0f, G}), m.gravity,
                         1e-4f);
        assert_vec3_near(quat_rotate(fit.attitude, w0), m.wrist, 1e-5f);
        /* The global fit too. */
        attitude_fit_t global = attitude_global_fit(&WEIGHTED, &m, 30);
        assert_near(quat_norm(global.attitude), 1.0f, 3.6e-7f);
        assert_vec3_near(quat_rotate(global.attitude, w0), m.wrist, 1e-5f);
    }
}

static void test_singular_undamped_does_not_blow_up(void **state)
{
    (void)state;
    /* Without damping the singular normal equations are refused (the step is not taken) or,
     * where rounding leaves a tiny positive determinant, give a huge Gibbs step; either way the
     * result must stay a finite unit quaternion. */
    attitude_solver_t solver = WEIGHTED;
    solver.damping = 0.0f;
    vec3_t w0 = arm_wrist_in_upper_arm(1.0f, LU, LF); /* straight arm: [0, 0, -0.57] */
    test_rng_t rng = test_rng_seeded(609);
    for (int n = 0; n < 100; n++) {
        /* Hanging straight with any swivel: the truth is a rotation about z. */
        quat_t truth = test_quat_axis_angle((vec3_t){0.0f, 0.0f, 1.0f},
                                            (double)test_uniform(&rng, -3.0f, 3.0f));
        attitude_measurement_t m = {quat_rotate_inverse(truth, (vec3_t){0.0f, 0.0f, G}),
                                    quat_rotate(truth, w0), w0};
        attitude_fit_t fit = attitude_gauss_newton(&solver, &m, offset(&rng, truth, 0.2f), 30);
        assert_true(isfinite(fit.attitude.w) && isfinite(fit.attitude.x) &&
                    isfinite(fit.attitude.y) && isfinite(fit.attitude.z));
        assert_near(quat_norm(fit.attitude), 1.0f, 3.6e-7f);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_cost_definition),
        cmocka_unit_test(test_converges_from_10_to_30_degrees),
        cmocka_unit_test(test_iteration_limit_is_respected),
        cmocka_unit_test(test_quadratic_convergence),
        cmocka_unit_test(test_error_sequence_from_0_2_rad),
        cmocka_unit_test(test_step_is_newton_step_of_the_cost),
        cmocka_unit_test(test_printed_gravity_sign_lands_180_degrees_off),
        cmocka_unit_test(test_global_fit_finds_truth),
        cmocka_unit_test(test_singular_vertical_wrist_stays_finite),
        cmocka_unit_test(test_singular_undamped_does_not_blow_up),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
