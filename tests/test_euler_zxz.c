/* The zxz operator T of eq 11 and its inverse (docs/method.md).
 *
 * Tolerances: float32 epsilon 1.2e-7. A quaternion built from float cos/sin of half angles and
 * one or two products carries a few ulp of values ~1: 1e-6. Angles recovered by atan2 from
 * such a quaternion carry ~1e-6 / |sin(l2/2)| (or / |cos(l2/2)|) near the singular postures,
 * so angle comparisons keep l2 away from them or scale the tolerance. */
#include "test_support.h"

#include <math.h>
#include <stdlib.h>

#include "armpose/euler_zxz.h"

#define PI_F 3.14159265358979323846f
#define TWO_PI_F 6.28318530717958647692f
#define TOL_QUAT 1e-6f

static quat_t qz(float angle)
{
    return test_quat_axis_angle((vec3_t){0.0f, 0.0f, 1.0f}, (double)angle);
}

static quat_t qx(float angle)
{
    return test_quat_axis_angle((vec3_t){1.0f, 0.0f, 0.0f}, (double)angle);
}

/* a - b reduced to [-pi, pi]. */
static float wrapped_difference(float a, float b)
{
    double d = fmod((double)a - (double)b, 2.0 * (double)PI_F);
    if (d > (double)PI_F) {
        d -= 2.0 * (double)PI_F;
    } else if (d < -(double)PI_F) {
        d += 2.0 * (double)PI_F;
    }
    return (float)d;
}

static void test_to_quat_is_product_of_elementary_rotations(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(201);
    for (int n = 0; n < 1000; n++) {
        float l[3] = {test_uniform(&rng, -7.0f, 7.0f), test_uniform(&rng, -7.0f, 7.0f),
                      test_uniform(&rng, -7.0f, 7.0f)};
        quat_t expected = quat_multiply(quat_multiply(qz(l[0]), qx(l[1])), qz(l[2]));
        /* Equal as quaternions (sign included), not just as rotations: two products. */
        assert_quat_near(zxz_to_quat(l), expected, TOL_QUAT);
    }
}

static void test_to_quat_closed_form_eq11(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(202);
    for (int n = 0; n < 1000; n++) {
        float l[3] = {test_uniform(&rng, -4.0f, 4.0f), test_uniform(&rng, -4.0f, 4.0f),
                      test_uniform(&rng, -4.0f, 4.0f)};
        /* Eq 11 in double: [c cos(S), s cos(D), s sin(D), c sin(S)], S = (l1 + l3)/2,
         * D = (l1 - l3)/2, c, s = cos, sin(l2/2). */
        double sum = 0.5 * ((double)l[0] + (double)l[2]);
        double difference = 0.5 * ((double)l[0] - (double)l[2]);
        double c = cos(0.5 * (double)l[1]), s = sin(0.5 * (double)l[1]);
        quat_t expected = {(float)(c * cos(sum)), (float)(s * cos(difference)),
                           (float)(s * sin(difference)), (float)(c * sin(sum))};
        /* Float half-angle sums of arguments up to 4 and float cos/sin: a few ulp. */
        assert_quat_near(zxz_to_quat(l), expected, 5e-7f);
    }
}

static void test_to_quat_known_rotations(void **state)
{
    (void)state;
    /* T(pi/2, 0, 0) is +90 degrees about z: x -> y. T(0, pi/2, 0): y -> z. T(0, 0, pi/2) then
     * T(pi/2, pi/2, 0): intrinsic z-x'-z'' order, R = Rz(l1) Rx(l2) Rz(l3), so
     * T(pi/2, pi/2, 0) x = Rz(pi/2) Rx(pi/2) x = Rz(pi/2) x = y, and
     * T(pi/2, pi/2, 0) y = Rz(pi/2) z = z. A few ulp of values ~1. */
    float a[3] = {PI_F / 2.0f, 0.0f, 0.0f}, b[3] = {0.0f, PI_F / 2.0f, 0.0f};
    float c[3] = {PI_F / 2.0f, PI_F / 2.0f, 0.0f};
    assert_vec3_near(quat_rotate(zxz_to_quat(a), ((vec3_t){1.0f, 0.0f, 0.0f})),
                     ((vec3_t){0.0f, 1.0f, 0.0f}), 5e-7f);
    assert_vec3_near(quat_rotate(zxz_to_quat(b), ((vec3_t){0.0f, 1.0f, 0.0f})),
                     ((vec3_t){0.0f, 0.0f, 1.0f}), 5e-7f);
    assert_vec3_near(quat_rotate(zxz_to_quat(c), ((vec3_t){1.0f, 0.0f, 0.0f})),
                     ((vec3_t){0.0f, 1.0f, 0.0f}), 5e-7f);
    assert_vec3_near(quat_rotate(zxz_to_quat(c), ((vec3_t){0.0f, 1.0f, 0.0f})),
                     ((vec3_t){0.0f, 0.0f, 1.0f}), 5e-7f);
    /* T(0, 0, 0) is the identity, exactly. */
    float zero[3] = {0.0f, 0.0f, 0.0f};
    assert_quat_near(zxz_to_quat(zero), QUAT_IDENTITY, 0.0f);
}

static void test_round_trip_default_branch(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(203);
    for (int n = 0; n < 2000; n++) {
        /* l2 at least 0.02 from 0 and pi: angle errors up to ~1e-6 / sin(0.01) = 1e-4. */
        float l[3] = {test_uniform(&rng, -PI_F, PI_F), test_uniform(&rng, 0.02f, PI_F - 0.02f),
                      test_uniform(&rng, -PI_F, PI_F)};
        float out[3];
        bool gimbal = zxz_from_quat(zxz_to_quat(l), NULL, out);
        assert_false(gimbal);
        double conditioning = fmin(fabs(sin(0.5 * (double)l[1])), fabs(cos(0.5 * (double)l[1])));
        float tol = (float)(1e-6 / conditioning);
        /* Default branch: l2 in [0, pi], l1, l3 in [-pi, pi] (pi itself may come out as
         * either end), the same angles as the input modulo 2 pi. */
        assert_true(out[1] >= 0.0f && out[1] <= PI_F);
        assert_true(fabsf(out[0]) <= PI_F && fabsf(out[2]) <= PI_F);
        assert_near(wrapped_difference(out[0], l[0]), 0.0f, tol);
        assert_near(out[1], l[1], tol);
        assert_near(wrapped_difference(out[2], l[2]), 0.0f, tol);
        assert_same_rotation(zxz_to_quat(out), zxz_to_quat(l), TOL_QUAT);
    }
}

static void test_round_trip_negative_l2_is_the_other_branch(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(204);
    for (int n = 0; n < 1000; n++) {
        float l[3] = {test_uniform(&rng, -PI_F, PI_F), test_uniform(&rng, -PI_F + 0.02f, -0.02f),
                      test_uniform(&rng, -PI_F, PI_F)};
        double conditioning = fmin(fabs(sin(0.5 * (double)l[1])), fabs(cos(0.5 * (double)l[1])));
        float tol = (float)(1e-6 / conditioning);
        float out[3];
        assert_false(zxz_from_quat(zxz_to_quat(l), NULL, out));
        /* Without history the default branch: (l1 + pi, -l2, l3 + pi) modulo 2 pi. */
        assert_near(wrapped_difference(out[0], l[0] + PI_F), 0.0f, tol);
        assert_near(out[1], -l[1], tol);
        assert_near(wrapped_difference(out[2], l[2] + PI_F), 0.0f, tol);
        assert_same_rotation(zxz_to_quat(out), zxz_to_quat(l), TOL_QUAT);
        /* With the true angles as history, the true branch itself. */
        assert_false(zxz_from_quat(zxz_to_quat(l), l, out));
        assert_near(out[0], l[0], tol);
        assert_near(out[1], l[1], tol);
        assert_near(out[2], l[2], tol);
    }
}

static void test_round_trip_random_quaternions(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(205);
    for (int n = 0; n < 2000; n++) {
        quat_t q = test_random_quat(&rng);
        float out[3];
        bool gimbal = zxz_from_quat(q, NULL, out);
        assert_true(out[1] >= 0.0f && out[1] <= PI_F);
        /* The rotation is reproduced everywhere, a few ulp of values ~1 (at gimbal lock,
         * which a uniform sample essentially never hits, up to 2 * ZXZ_GIMBAL_EPSILON). */
        assert_same_rotation(zxz_to_quat(out), q, gimbal ? 2.0f * ZXZ_GIMBAL_EPSILON : TOL_QUAT);
    }
}

static void test_gimbal_lock_at_zero(void **state)
{
    (void)state;
    /* l2 = 0: only l1 + l3 = 0.3 is defined. */
    float l[3] = {0.7f, 0.0f, -0.4f};
    quat_t q = zxz_to_quat(l);
    float previous[3] = {1.2f, 0.1f, 0.5f};
    float out[3];
    assert_true(zxz_from_quat(q, previous, out));
    assert_true(out[0] == previous[0]); /* held exactly */
    assert_near(out[1], 0.0f, 1e-6f);
    /* l3 = 0.3 - 1.2, a few ulp of values ~1. */
    assert_near(out[2], 0.3f - 1.2f, 1e-6f);
    assert_same_rotation(zxz_to_quat(out), q, TOL_QUAT);

    /* Without history l1 = 0. */
    assert_true(zxz_from_quat(q, NULL, out));
    assert_true(out[0] == 0.0f);
    assert_near(out[2], 0.3f, 1e-6f);
    assert_same_rotation(zxz_to_quat(out), q, TOL_QUAT);

    /* -q is the same rotation and gives the same angles (modulo 2 pi for l3). */
    assert_true(zxz_from_quat((quat_t){-q.w, -q.x, -q.y, -q.z}, previous, out));
    assert_true(out[0] == previous[0]);
    assert_near(out[2], 0.3f - 1.2f, 1e-6f);
}

static void test_gimbal_lock_at_pi(void **state)
{
    (void)state;
    /* l2 = pi: only l1 - l3 = 1.1 is defined. */
    float l[3] = {0.7f, PI_F, -0.4f};
    quat_t q = zxz_to_quat(l);
    float previous[3] = {-2.0f, 3.0f, -3.0f};
    float out[3];
    assert_true(zxz_from_quat(q, previous, out));
    assert_true(out[0] == previous[0]);
    assert_near(out[1], PI_F, 1e-6f);
    /* l3 = l1 - 1.1 = -3.1 (closest turn to previous[2] = -3). */
    assert_near(out[2], -2.0f - 1.1f, 2e-6f);
    assert_same_rotation(zxz_to_quat(out), q, TOL_QUAT);

    assert_true(zxz_from_quat(q, NULL, out));
    assert_true(out[0] == 0.0f);
    assert_near(out[1], PI_F, 1e-6f);
    assert_near(out[2], -1.1f, 2e-6f);
    assert_same_rotation(zxz_to_quat(out), q, TOL_QUAT);
}

static void test_gimbal_threshold(void **state)
{
    (void)state;
    /* The flag follows ZXZ_GIMBAL_EPSILON on sin(l2/2) and cos(l2/2): inside by a factor 2
     * and outside by a factor 2. */
    const float inside = 2.0f * 0.5f * ZXZ_GIMBAL_EPSILON,
                outside = 2.0f * 2.0f * ZXZ_GIMBAL_EPSILON;
    float out[3];
    float a[3] = {0.3f, inside, 0.2f}, b[3] = {0.3f, outside, 0.2f};
    float c[3] = {0.3f, PI_F - inside, 0.2f}, d[3] = {0.3f, PI_F - outside, 0.2f};
    float e[3] = {0.3f, -inside, 0.2f};
    assert_true(zxz_from_quat(zxz_to_quat(a), NULL, out));
    /* Inside the band the rotation is reproduced to the discarded component, 2 sin(l2/2). */
    assert_same_rotation(zxz_to_quat(out), zxz_to_quat(a), 2.0f * ZXZ_GIMBAL_EPSILON);
    assert_false(zxz_from_quat(zxz_to_quat(b), NULL, out));
    assert_true(zxz_from_quat(zxz_to_quat(c), NULL, out));
    assert_same_rotation(zxz_to_quat(out), zxz_to_quat(c), 2.0f * ZXZ_GIMBAL_EPSILON);
    assert_false(zxz_from_quat(zxz_to_quat(d), NULL, out));
    assert_true(zxz_from_quat(zxz_to_quat(e), NULL, out));
}

/* Feeds a trajectory of angles through T and back with history; checks that the recovered
 * angles never jump by more than max_jump and reproduce the rotation. Returns the last. */
static void sweep(const float (*path)[3], int count, const float start[3], float max_jump,
                  float out_last[3])
{
    float previous[3] = {start[0], start[1], start[2]};
    for (int k = 0; k < count; k++) {
        float out[3];
        bool gimbal = zxz_from_quat(zxz_to_quat(path[k]), previous, out);
        for (int i = 0; i < 3; i++) {
            if (!(fabsf(out[i] - previous[i]) <= max_jump)) {
                print_error("step %d: angle %d jumped %.9g -> %.9g (limit %.3g); input "
                            "[%.9g %.9g %.9g]\n",
                            k, i + 1, (double)previous[i], (double)out[i], (double)max_jump,
                            (double)path[k][0], (double)path[k][1], (double)path[k][2]);
                fail();
            }
        }
        assert_same_rotation(zxz_to_quat(out), zxz_to_quat(path[k]),
                             gimbal ? 2.0f * ZXZ_GIMBAL_EPSILON : TOL_QUAT);
        previous[0] = out[0];
        previous[1] = out[1];
        previous[2] = out[2];
    }
    out_last[0] = previous[0];
    out_last[1] = previous[1];
    out_last[2] = previous[2];
}

#define SWEEP_STEPS 301

static void test_continuity_through_l2_zero(void **state)
{
    (void)state;
    /* l2 from +0.3 to -0.3 in steps of 0.002 through exactly 0, l1 and l3 fixed. */
    static float path[SWEEP_STEPS][3];
    for (int k = 0; k < SWEEP_STEPS; k++) {
        path[k][0] = 0.8f;
        path[k][1] = (float)(150 - k) * 0.002f;
        path[k][2] = -0.5f;
    }
    assert_true(path[150][1] == 0.0f);
    float last[3];
    /* Step 0.002; the angles themselves carry ~1e-6 / sin(0.001) = 1e-3 near l2 = 0. */
    sweep((const float(*)[3])path, SWEEP_STEPS, path[0], 0.002f + 2e-3f, last);
    /* It followed -l2 instead of jumping l1, l3 by pi. */
    assert_near(last[0], 0.8f, 1e-5f);
    assert_near(last[1], -0.3f, 1e-6f);
    assert_near(last[2], -0.5f, 1e-5f);

    /* And back. */
    for (int k = 0; k < SWEEP_STEPS; k++) {
        path[k][1] = -path[k][1];
    }
    sweep((const float(*)[3])path, SWEEP_STEPS, path[0], 0.002f + 2e-3f, last);
    assert_near(last[0], 0.8f, 1e-5f);
    assert_near(last[1], 0.3f, 1e-6f);
    assert_near(last[2], -0.5f, 1e-5f);
}

static void test_continuity_through_gimbal_band(void **state)
{
    (void)state;
    /* Fine steps (2e-5) through the band |sin(l2/2)| < ZXZ_GIMBAL_EPSILON around l2 = 0.
     * Inside it l2 comes out as |l2| (the sign is not observable there), so l2 may step by up
     * to the band's width, 4 * ZXZ_GIMBAL_EPSILON, once on the way out; l1 and l3 stay within
     * ~1e-6 / sin(1e-4) = 1e-2 of the truth at the band's edge. */
    static float path[SWEEP_STEPS][3];
    for (int k = 0; k < SWEEP_STEPS; k++) {
        path[k][0] = -2.0f;
        path[k][1] = (float)(150 - k) * 2e-5f;
        path[k][2] = 1.0f;
    }
    float last[3];
    sweep((const float(*)[3])path, SWEEP_STEPS, path[0], 4.0f * ZXZ_GIMBAL_EPSILON + 2e-5f, last);
    /* At l2 = -3e-3 the angles carry 1e-6 / 1.5e-3 ~ 7e-4. */
    assert_near(last[0], -2.0f, 1e-3f);
    assert_near(last[1], -3e-3f, 1e-6f);
    assert_near(last[2], 1.0f, 1e-3f);
}

static void test_continuity_through_l2_pi(void **state)
{
    (void)state;
    /* l2 from pi - 0.3 to pi + 0.3 through exactly pi (as a float), l1 and l3 fixed. The
     * continuous solution beyond pi is l2 = pi + delta, i.e. -(pi - delta) shifted by 2 pi:
     * it must neither jump l1, l3 by pi nor l2 by 2 pi. */
    static float path[SWEEP_STEPS][3];
    for (int k = 0; k < SWEEP_STEPS; k++) {
        path[k][0] = 0.8f;
        path[k][1] = PI_F + (float)(k - 150) * 0.002f;
        path[k][2] = -0.5f;
    }
    assert_true(path[150][1] == PI_F);
    float last[3];
    sweep((const float(*)[3])path, SWEEP_STEPS, path[0], 0.002f + 2e-3f, last);
    assert_near(last[0], 0.8f, 1e-5f);
    assert_near(last[1], PI_F + 0.3f, 1e-6f);
    assert_near(last[2], -0.5f, 1e-5f);
}

static void test_continuity_when_l1_and_l3_wrap(void **state)
{
    (void)state;
    /* l1 from 2.5 to 2.5 + 4 pi (two turns past +-pi), l3 from -2.5 down by 2 turns, l2 = 1.
     * The outputs follow with 2 pi shifts instead of wrapping back to (-pi, pi]. */
    enum {
        STEPS = 1000
    };
    static float path[STEPS][3];
    for (int k = 0; k < STEPS; k++) {
        float t = (float)k / (float)(STEPS - 1);
        path[k][0] = 2.5f + 2.0f * TWO_PI_F * t;
        path[k][1] = 1.0f;
        path[k][2] = -2.5f - 2.0f * TWO_PI_F * t;
    }
    float last[3];
    /* Step 4 pi / 1000 = 0.0126 rad, plus a few ulp of values ~15. */
    sweep((const float(*)[3])path, STEPS, path[0], 0.0126f + 1e-5f, last);
    /* Values ~15: a few ulp (1e-6 each) of the accumulated angle. */
    assert_near(last[0], path[STEPS - 1][0], 2e-5f);
    assert_near(last[1], 1.0f, 2e-6f);
    assert_near(last[2], path[STEPS - 1][2], 2e-5f);
}

static void test_random_continuous_path_is_tracked(void **state)
{
    (void)state;
    /* A random smooth walk in angle space that crosses l2 = 0 and l2 = pi several times.
     * Starting from the truth, the recovered angles must equal the true path (not only modulo
     * 2 pi or the other branch) wherever the posture is not near-singular. */
    test_rng_t rng = test_rng_seeded(206);
    enum {
        STEPS = 20000
    };
    float truth[3] = {0.3f, 0.5f, -0.2f};
    float velocity[3] = {0.0f, 0.0f, 0.0f};
    float previous[3] = {truth[0], truth[1], truth[2]};
    int crossings_zero = 0, crossings_pi = 0;
    for (int k = 0; k < STEPS; k++) {
        float old_l2 = truth[1];
        for (int i = 0; i < 3; i++) {
            velocity[i] = 0.99f * velocity[i] + test_uniform(&rng, -1e-3f, 1e-3f);
            truth[i] += velocity[i];
        }
        double floor_old = floor((double)old_l2 / (double)PI_F);
        double floor_new = floor((double)truth[1] / (double)PI_F);
        if (floor_old != floor_new) {
            /* Crossed m pi: even m is l2 = 0 (mod 2 pi), odd m is l2 = pi. */
            long m = labs((long)fmax(floor_old, floor_new));
            if (m % 2 == 0) {
                crossings_zero++;
            } else {
                crossings_pi++;
            }
        }
        float out[3];
        bool gimbal = zxz_from_quat(zxz_to_quat(truth), previous, out);
        double conditioning =
            fmin(fabs(sin(0.5 * (double)truth[1])), fabs(cos(0.5 * (double)truth[1])));
        assert_same_rotation(zxz_to_quat(out), zxz_to_quat(truth),
                             gimbal ? 2.0f * ZXZ_GIMBAL_EPSILON : TOL_QUAT);
        if (conditioning > 0.01) {
            /* ~1e-6 / conditioning for this sample, plus what the held l1 may have drifted
             * from the truth while passing through a band (|l1 step| <~ 0.1 per sample there,
             * but the band is crossed in one or two samples at these speeds). */
            float tol = (float)(2e-6 / conditioning) + 1e-5f * fabsf(truth[0]) + 2e-4f;
            if (!(fabsf(out[0] - truth[0]) <= tol && fabsf(out[1] - truth[1]) <= tol &&
                  fabsf(out[2] - truth[2]) <= tol)) {
                print_error("step %d: [%.7g %.7g %.7g], truth [%.7g %.7g %.7g]\n", k,
                            (double)out[0], (double)out[1], (double)out[2], (double)truth[0],
                            (double)truth[1], (double)truth[2]);
                fail();
            }
        }
        previous[0] = out[0];
        previous[1] = out[1];
        previous[2] = out[2];
    }
    /* The walk did exercise both singular postures. */
    assert_true(crossings_zero >= 2);
    assert_true(crossings_pi >= 2);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_to_quat_is_product_of_elementary_rotations),
        cmocka_unit_test(test_to_quat_closed_form_eq11),
        cmocka_unit_test(test_to_quat_known_rotations),
        cmocka_unit_test(test_round_trip_default_branch),
        cmocka_unit_test(test_round_trip_negative_l2_is_the_other_branch),
        cmocka_unit_test(test_round_trip_random_quaternions),
        cmocka_unit_test(test_gimbal_lock_at_zero),
        cmocka_unit_test(test_gimbal_lock_at_pi),
        cmocka_unit_test(test_gimbal_threshold),
        cmocka_unit_test(test_continuity_through_l2_zero),
        cmocka_unit_test(test_continuity_through_gimbal_band),
        cmocka_unit_test(test_continuity_through_l2_pi),
        cmocka_unit_test(test_continuity_when_l1_and_l3_wrap),
        cmocka_unit_test(test_random_continuous_path_is_tracked),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
