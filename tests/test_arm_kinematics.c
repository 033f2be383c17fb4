/* Arm kinematics: forward (eqs 1-3, 40) and the elbow/wrist inverse parts (eqs 12-15),
 * docs/method.md.
 *
 * Tolerances: float32 epsilon 1.2e-7. Positions are ~0.6 m, so a few ulp of them is ~2e-7 m;
 * rotations of them add a few ulp of values ~1: 1e-6 m. Quaternion products: a few ulp of
 * values ~1, 1e-6. */
#include "test_support.h"

#include <math.h>

#include "armpose/arm_kinematics.h"
#include "armpose/euler_zxz.h"

#define PI_F 3.14159265358979323846f
#define LU 0.30f
#define LF 0.27f
#define TOL_POS 1e-6f
#define TOL_QUAT 1e-6f

static quat_t axis_angle(float x, float y, float z, float angle)
{
    return test_quat_axis_angle((vec3_t){x, y, z}, (double)angle);
}

/* Joint angles in human ranges: shoulder zxz anywhere but away from theta2 = 0 by nothing in
 * particular, elbow from full flexion (about -1.0 rad, 145 degrees from extension) to
 * nearly full extension (1.5 rad, 4 degrees short), wrist zxz. */
static void random_angles(test_rng_t *rng, float theta[7])
{
    theta[0] = test_uniform(rng, -PI_F, PI_F);
    theta[1] = test_uniform(rng, 0.0f, PI_F);
    theta[2] = test_uniform(rng, -PI_F, PI_F);
    theta[3] = test_uniform(rng, -1.0f, 1.5f);
    theta[4] = test_uniform(rng, -PI_F, PI_F);
    theta[5] = test_uniform(rng, -1.5f, 1.5f);
    theta[6] = test_uniform(rng, -PI_F, PI_F);
}

static void test_forward_known_postures(void **state)
{
    (void)state;
    /* All zero: the upper arm hangs along -z, the forearm points along x (90 degree elbow). */
    float zero[7] = {0};
    arm_pose_t pose = arm_forward(zero, LU, LF);
    assert_vec3_near(pose.elbow_m, ((vec3_t){0.0f, 0.0f, -LU}), 0.0f);
    assert_vec3_near(pose.wrist_m, ((vec3_t){LF, 0.0f, -LU}), 0.0f);
    assert_quat_near(pose.qh, QUAT_IDENTITY, 0.0f);
    /* theta4 = pi/2: full extension, the arm hangs straight. cos(pi/2 as a float) = -4.4e-8. */
    float straight[7] = {0.0f, 0.0f, 0.0f, PI_F / 2.0f, 0.0f, 0.0f, 0.0f};
    pose = arm_forward(straight, LU, LF);
    assert_vec3_near(pose.wrist_m, ((vec3_t){0.0f, 0.0f, -LU - LF}), 1e-7f);
    /* theta2 = pi/2 with theta1 = 0: the upper arm raised about x to point along +y, the
     * forearm still along x. */
    float raised[7] = {0.0f, PI_F / 2.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f};
    pose = arm_forward(raised, LU, LF);
    assert_vec3_near(pose.elbow_m, ((vec3_t){0.0f, LU, 0.0f}), TOL_POS);
    assert_vec3_near(pose.wrist_m, ((vec3_t){LF, LU, 0.0f}), TOL_POS);
    /* theta1 = pi/2 on top: the whole arm turned +90 degrees about z. */
    float turned[7] = {PI_F / 2.0f, PI_F / 2.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f};
    pose = arm_forward(turned, LU, LF);
    assert_vec3_near(pose.elbow_m, ((vec3_t){-LU, 0.0f, 0.0f}), TOL_POS);
    assert_vec3_near(pose.wrist_m, ((vec3_t){-LU, LF, 0.0f}), TOL_POS);
}

static void test_forward_chain(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(301);
    for (int n = 0; n < 1000; n++) {
        float t[7];
        random_angles(&rng, t);
        arm_pose_t pose = arm_forward(t, LU, LF);
        /* The segments from elementary rotations built here, not with zxz_to_quat. */
        quat_t qs =
            quat_multiply(quat_multiply(axis_angle(0, 0, 1, t[0]), axis_angle(1, 0, 0, t[1])),
                          axis_angle(0, 0, 1, t[2]));
        quat_t qe = axis_angle(0, 1, 0, t[3]);
        quat_t qw =
            quat_multiply(quat_multiply(axis_angle(0, 0, 1, t[4]), axis_angle(1, 0, 0, t[5])),
                          axis_angle(0, 0, 1, t[6]));
        assert_quat_near(pose.qs, qs, TOL_QUAT);
        assert_quat_near(pose.qe, qe, TOL_QUAT);
        assert_quat_near(pose.qw, qw, TOL_QUAT);
        /* qh = qs * qe * qw: two more products. */
        assert_quat_near(pose.qh, quat_multiply(quat_multiply(qs, qe), qw), 2.0f * TOL_QUAT);
        /* Elbow at R(qs) [0, 0, -lu]. */
        assert_vec3_near(pose.elbow_m, quat_rotate(qs, ((vec3_t){0.0f, 0.0f, -LU})), TOL_POS);
        /* Wrist = elbow + R(qs qe) [lf, 0, 0]: the forearm along x of the elbow frame. */
        vec3_t wrist =
            vec3_add(pose.elbow_m, quat_rotate(quat_multiply(qs, qe), ((vec3_t){LF, 0.0f, 0.0f})));
        assert_vec3_near(pose.wrist_m, wrist, TOL_POS);
        /* Segment lengths and the elbow's interior angle: cos = -sin(theta4) (theta4 = 0 is a
         * right angle, pi/2 straight). */
        vec3_t upper = vec3_scale(pose.elbow_m, -1.0f);
        vec3_t fore = vec3_sub(pose.wrist_m, pose.elbow_m);
        assert_near(vec3_norm(upper), LU, TOL_POS);
        assert_near(vec3_norm(fore), LF, TOL_POS);
        assert_near(vec3_dot(upper, fore) / (LU * LF), -sinf(t[3]), 1e-5f);
    }
}

static void test_wrist_distance_eq12(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(302);
    for (int n = 0; n < 1000; n++) {
        float t[7];
        random_angles(&rng, t);
        arm_pose_t pose = arm_forward(t, LU, LF);
        /* |w|^2 = lu^2 + lf^2 + 2 lu lf sin(theta4) (docs/method.md), in double on the float
         * theta4. The FK wrist's components carry a few ulp of 0.57 m (rotated by qs), ~3e-7,
         * so |w|^2 carries ~2 |w| 3e-7 = 3.4e-7. */
        double s = sin((double)t[3]);
        double lu = (double)LU, lf = (double)LF;
        double expected = lu * lu + lf * lf + 2.0 * lu * lf * s;
        assert_near(vec3_dot(pose.wrist_m, pose.wrist_m), (float)expected, 6e-7f);
    }
}

static void test_inverse_round_trip(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(303);
    float worst = 0.0f;
    for (int n = 0; n < 2000; n++) {
        float t[7];
        random_angles(&rng, t);
        arm_pose_t pose = arm_forward(t, LU, LF);
        bool out_of_reach = true;
        float s = arm_elbow_sine(pose.wrist_m, LU, LF, &out_of_reach);
        assert_false(out_of_reach);
        /* sin(theta4) = (|w|^2 - lu^2 - lf^2) / (2 lu lf): |w|^2 ~ 0.33 carries up to ~3.4e-7
         * (above) and the denominator is 0.162, so the sine carries up to ~2e-6 (1.5e-6
         * measured); the arcsine divides by cos(theta4). That is 1e-5 up to theta4 = 1.3
         * rad (15 degrees short of extension) and 3.6e-5 at 1.5 rad: eq 12 is
         * ill-conditioned at full extension (docs/method.md). */
        float theta4 = asinf(s);
        float cosine = cosf(t[3]);
        assert_near(theta4, t[3], 2.5e-6f / cosine + 1e-6f);
        if (t[3] <= 1.3f) {
            assert_near(theta4, t[3], 1e-5f);
        }
        worst = fmaxf(worst, fabsf(theta4 - t[3]) * cosine);
        /* w0' of eq 13 rotated by qs reproduces the wrist, and equals Q_t w0 Q_t* in closed
         * form [lf cos t4, 0, -lu - lf sin t4]. Its x = lf sqrt(1 - s^2) inherits the sine's
         * error amplified by tan(theta4): lf * 1e-6 * tan(theta4) on top of a few ulp. */
        float tol = 2.0f * TOL_POS + LF * 1e-6f * fabsf(tanf(t[3]));
        vec3_t w0 = arm_wrist_in_upper_arm(s, LU, LF);
        assert_vec3_near(quat_rotate(pose.qs, w0), pose.wrist_m, tol);
        assert_vec3_near(w0, ((vec3_t){LF * cosf(t[3]), 0.0f, -LU - LF * sinf(t[3])}), tol);
        assert_near(vec3_norm(w0), vec3_norm(pose.wrist_m), TOL_POS);
    }
    print_message("worst theta4 error times cos(theta4): %.3g rad\n", (double)worst);
}

static void test_wrist_in_upper_arm_closed_form(void **state)
{
    (void)state;
    /* Exact points: s = 0 (right angle), 1 (straight), -1 (folded onto the upper arm). */
    assert_vec3_near(arm_wrist_in_upper_arm(0.0f, LU, LF), ((vec3_t){LF, 0.0f, -LU}), 0.0f);
    assert_vec3_near(arm_wrist_in_upper_arm(1.0f, LU, LF), ((vec3_t){0.0f, 0.0f, -LU - LF}), 0.0f);
    assert_vec3_near(arm_wrist_in_upper_arm(-1.0f, LU, LF), ((vec3_t){0.0f, 0.0f, -LU + LF}), 0.0f);
    /* s = 0.6: cos = 0.8, both exact to an ulp. */
    assert_vec3_near(arm_wrist_in_upper_arm(0.6f, LU, LF),
                     ((vec3_t){LF * 0.8f, 0.0f, -LU - LF * 0.6f}), 1e-7f);
    /* Robust to a sine a rounding error beyond 1: no NaN. */
    vec3_t w = arm_wrist_in_upper_arm(1.0000001f, LU, LF);
    assert_near(w.x, 0.0f, 0.0f);
}

static void test_elbow_quat_eq40(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(304);
    for (int n = 0; n < 1000; n++) {
        float t4 = test_uniform(&rng, -PI_F, PI_F);
        quat_t qe = arm_elbow_quat(t4);
        /* qy(theta4), sign included. */
        assert_quat_near(qe, axis_angle(0, 1, 0, t4), 2.4e-7f);
        /* T([pi/2, theta4, -pi/2]) of eq 40: the same quaternion, not only the same rotation
         * (the half angles of +-pi/2 round: a few ulp of values ~1). */
        float angles[3] = {PI_F / 2.0f, t4, -PI_F / 2.0f};
        assert_quat_near(zxz_to_quat(angles), qe, TOL_QUAT);
        /* It turns the forearm's x axis into [cos t4, 0, -sin t4]. */
        assert_vec3_near(quat_rotate(qe, ((vec3_t){1.0f, 0.0f, 0.0f})),
                         ((vec3_t){cosf(t4), 0.0f, -sinf(t4)}), 5e-7f);
    }
}

static void test_out_of_reach_is_clipped_and_flagged(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(305);
    for (int n = 0; n < 200; n++) {
        vec3_t direction = test_random_unit_vec3(&rng);
        bool out = false;
        /* Beyond lu + lf = 0.57. */
        float far = test_uniform(&rng, LU + LF + 1e-3f, 2.0f);
        assert_near(arm_elbow_sine(vec3_scale(direction, far), LU, LF, &out), 1.0f, 0.0f);
        assert_true(out);
        /* Closer than |lu - lf| = 0.03. */
        float near = test_uniform(&rng, 0.0f, LU - LF - 1e-3f);
        out = false;
        assert_near(arm_elbow_sine(vec3_scale(direction, near), LU, LF, &out), -1.0f, 0.0f);
        assert_true(out);
        /* In reach: not flagged, and within [-1, 1]. */
        float reach = test_uniform(&rng, LU - LF + 1e-3f, LU + LF - 1e-3f);
        out = true;
        float s = arm_elbow_sine(vec3_scale(direction, reach), LU, LF, &out);
        assert_false(out);
        assert_true(s > -1.0f && s < 1.0f);
        /* The value is eq 12 (relative few ulp of the 0.162 denominator's quotient). */
        float expected = (reach * reach - LU * LU - LF * LF) / (2.0f * LU * LF);
        assert_near(s, expected, 2e-6f);
    }
    /* NaN is flagged and not passed through silently as in reach. */
    bool out = false;
    (void)arm_elbow_sine((vec3_t){NAN, 0.0f, 0.0f}, LU, LF, &out);
    assert_true(out);
}

/* The estimator's Q_e from sin(theta4) equals eq 40's from the angle on the whole branch. */
static void test_elbow_quat_from_sine(void **state)
{
    (void)state;
    for (int i = -100; i <= 100; i++) {
        float s = 0.01f * (float)i;
        /* Half-angle formulas and sqrt against cosf/sinf of asinf: a few ulp of values ~1. */
        assert_quat_near(arm_elbow_quat_from_sine(s), arm_elbow_quat(asinf(s)), 6e-7f);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_elbow_quat_from_sine),
        cmocka_unit_test(test_forward_known_postures),
        cmocka_unit_test(test_forward_chain),
        cmocka_unit_test(test_wrist_distance_eq12),
        cmocka_unit_test(test_inverse_round_trip),
        cmocka_unit_test(test_wrist_in_upper_arm_closed_form),
        cmocka_unit_test(test_elbow_quat_eq40),
        cmocka_unit_test(test_out_of_reach_is_clipped_and_flagged),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
