/* Gravity from two accelerometers on the humeral axis (eq 5 cross-weighted, docs/method.md,
 * 1.6, 2.3, 2.4).
 *
 * Synthetic truth for a fixed shoulder and on-axis points: the acceleration of a point at
 * distance d along the axis is linear in d, a(d) = d k (k = alpha x u + omega x (omega x u)
 * for the axis direction u, here an arbitrary vector), and the accelerometer reads the
 * specific force f(d) = R^T (a(d) - [0, 0, -9.81]).
 *
 * Tolerances: float32 epsilon 1.2e-7. Specific forces up to ~70 m/s^2 (7 g impacts) combined
 * with weights up to 1.83: a few ulp of 130 m/s^2, ~3e-5 m/s^2; the truth R^T [0, 0, 9.81]
 * itself carries a few ulp of 9.81. */
#include "test_support.h"

#include <math.h>

#include "armpose/two_point_gravity.h"

#define G 9.81f
#define D_A 0.10f
#define D_B 0.22f

/* A point d down the humeral axis. */
static vec3_t on_axis(float d)
{
    return (vec3_t){0.0f, 0.0f, -d};
}

/* f(d) = R^T (d k + [0, 0, g]) in double, rounded once. */
static vec3_t specific_force(quat_t attitude, vec3_t k, double d)
{
    vec3_t a = {(float)(d * (double)k.x), (float)(d * (double)k.y),
                (float)(d * (double)k.z + (double)G)};
    return quat_rotate_inverse(attitude, a);
}

static void test_init_weights(void **state)
{
    (void)state;
    two_point_gravity_t gravity;
    assert_true(two_point_gravity_init(&gravity, on_axis(D_A), on_axis(D_B)));
    /* g = (L_A f_B - L_B f_A) / (L_A - L_B) with L = -d:
     * w_A = d_B / (d_B - d_A) = 11/6, w_B = -d_A / (d_B - d_A) = -5/6, a few ulp. */
    assert_near(gravity.weight_a, 11.0f / 6.0f, 4e-7f);
    assert_near(gravity.weight_b, -5.0f / 6.0f, 2e-7f);
    /* Gravity passes with gain 1, the linear dynamic part with gain 0: a few ulp. */
    assert_near(gravity.weight_a + gravity.weight_b, 1.0f, 4e-7f);
    assert_near(gravity.weight_a * D_A + gravity.weight_b * D_B, 0.0f, 1e-7f);
    /* Noise gain sqrt(wa^2 + wb^2) for independent equal noise at A and B: about 2.0
     * (docs/method.md), exactly sqrt(146)/6 = 2.0138. */
    float gain = sqrtf(gravity.weight_a * gravity.weight_a + gravity.weight_b * gravity.weight_b);
    assert_near(gain, sqrtf(146.0f) / 6.0f, 1e-6f);
    assert_true(gain > 1.95f && gain < 2.05f);
    /* The order of the points does not matter. */
    two_point_gravity_t swapped;
    assert_true(two_point_gravity_init(&swapped, on_axis(D_B), on_axis(D_A)));
    assert_near(swapped.weight_a, gravity.weight_b, 2e-7f);
    assert_near(swapped.weight_b, gravity.weight_a, 4e-7f);
}

static void test_init_refuses_coincident_points(void **state)
{
    (void)state;
    two_point_gravity_t gravity = {123.0f, 456.0f, {7.0f, 8.0f, 9.0f}};
    assert_false(two_point_gravity_init(&gravity, on_axis(0.15f), on_axis(0.15f)));
    assert_false(two_point_gravity_init(&gravity, on_axis(0.0f), on_axis(0.0f)));
    /* Points on the shoulder centre and beyond it are legitimate. */
    assert_true(two_point_gravity_init(&gravity, on_axis(0.0f), on_axis(0.2f)));
    assert_near(gravity.weight_a, 1.0f, 0.0f);
    assert_near(gravity.weight_b, 0.0f, 0.0f);
}

static void test_exact_on_synthetic_truth(void **state)
{
    (void)state;
    two_point_gravity_t gravity;
    assert_true(two_point_gravity_init(&gravity, on_axis(D_A), on_axis(D_B)));
    test_rng_t rng = test_rng_seeded(401);
    for (int n = 0; n < 2000; n++) {
        quat_t attitude = test_random_quat(&rng);
        /* |k| up to ~300 m/s^2 per m: a(d_B) up to ~70 m/s^2 (7 g). */
        vec3_t k = test_random_vec3(&rng, -180.0f, 180.0f);
        vec3_t fa = specific_force(attitude, k, (double)D_A);
        vec3_t fb = specific_force(attitude, k, (double)D_B);
        vec3_t truth = quat_rotate_inverse(attitude, (vec3_t){0.0f, 0.0f, G});
        vec3_t g = two_point_gravity(&gravity, fa, fb);
        /* Float precision: a few ulp of the weighted inputs (|w_A f_A| <= 1.83 * 75), see the
         * header comment. */
        float scale = 1.84f * fmaxf(vec3_norm(fa), vec3_norm(fb)) + G;
        assert_vec3_near(g, truth, 4.0f * 1.2e-7f * scale);
    }
}

static void test_printed_uncrossed_form_fails(void **state)
{
    (void)state;
    /* Erratum (docs/method.md): the printed eq 5, (L_A f_A - L_B f_B) / (L_A - L_B), does not
     * cancel the dynamic part; it returns g + (d_A + d_B) R^T k instead. */
    two_point_gravity_t gravity;
    assert_true(two_point_gravity_init(&gravity, on_axis(D_A), on_axis(D_B)));
    test_rng_t rng = test_rng_seeded(402);
    for (int n = 0; n < 500; n++) {
        quat_t attitude = test_random_quat(&rng);
        vec3_t k = test_random_vec3(&rng, -50.0f, 50.0f);
        if (vec3_norm(k) < 10.0f) {
            continue;
        }
        vec3_t fa = specific_force(attitude, k, (double)D_A);
        vec3_t fb = specific_force(attitude, k, (double)D_B);
        vec3_t truth = quat_rotate_inverse(attitude, (vec3_t){0.0f, 0.0f, G});
        float la = -D_A, lb = -D_B;
        vec3_t printed =
            vec3_scale(vec3_sub(vec3_scale(fa, la), vec3_scale(fb, lb)), 1.0f / (la - lb));
        vec3_t predicted = vec3_add(truth, quat_rotate_inverse(attitude, vec3_scale(k, D_A + D_B)));
        assert_vec3_near(printed, predicted, 1e-4f);
        /* Wrong by |k| (d_A + d_B) = 0.32 |k| >= 3.2 m/s^2 here... */
        assert_true(vec3_norm(vec3_sub(printed, truth)) > 3.0f);
        /* ...while the corrected form is right on the same data. */
        assert_vec3_near(two_point_gravity(&gravity, fa, fb), truth, 4e-5f);
    }
}

static void test_static_arm_reads_gravity(void **state)
{
    (void)state;
    /* At rest both points read R^T [0, 0, +9.81] (docs/method.md), and so does the output:
     * a few ulp of 9.81 times the weights' sum 2.7. */
    two_point_gravity_t gravity;
    assert_true(two_point_gravity_init(&gravity, on_axis(D_A), on_axis(D_B)));
    vec3_t hanging = {0.0f, 0.0f, G};
    assert_vec3_near(two_point_gravity(&gravity, hanging, hanging), hanging, 1e-5f);
}

static void test_linear_in_inputs(void **state)
{
    (void)state;
    /* Unit inputs give the weights themselves: pins which input gets which weight. */
    two_point_gravity_t gravity;
    assert_true(two_point_gravity_init(&gravity, on_axis(D_A), on_axis(D_B)));
    vec3_t zero = {0.0f, 0.0f, 0.0f}, ex = {1.0f, 0.0f, 0.0f};
    assert_vec3_near(two_point_gravity(&gravity, ex, zero), ((vec3_t){gravity.weight_a, 0, 0}),
                     0.0f);
    assert_vec3_near(two_point_gravity(&gravity, zero, ex), ((vec3_t){gravity.weight_b, 0, 0}),
                     0.0f);
}

static void test_noise_gain_measured(void **state)
{
    (void)state;
    /* Independent unit-variance noise at A and B: the output's standard deviation per axis is
     * sqrt(wa^2 + wb^2) = 2.014. 20000 samples x 3 axes: the sample deviation's relative
     * standard error is 1/sqrt(2 * 60000) = 0.3%, so 2% is over 6 sigma. */
    two_point_gravity_t gravity;
    assert_true(two_point_gravity_init(&gravity, on_axis(D_A), on_axis(D_B)));
    test_rng_t rng = test_rng_seeded(403);
    double sum_sq = 0.0;
    int count = 0;
    for (int n = 0; n < 20000; n++) {
        /* Uniform on [-sqrt 3, sqrt 3]: unit variance. */
        vec3_t na = test_random_vec3(&rng, -1.7320508f, 1.7320508f);
        vec3_t nb = test_random_vec3(&rng, -1.7320508f, 1.7320508f);
        vec3_t out = two_point_gravity(&gravity, na, nb);
        sum_sq += (double)vec3_dot(out, out);
        count += 3;
    }
    double measured = sqrt(sum_sq / count);
    assert_near((float)measured, sqrtf(146.0f) / 6.0f, 0.02f * 2.014f);
}

/* Points off the axis (a band's radius, unequal for A and B): the weights still cancel the
 * part along the axis, the lever p_r = w_A p_A + w_B p_B carries the rest, and removing
 * alpha x p_r + omega x (omega x p_r) leaves gravity. The truth in double, rounded once;
 * tolerance as above plus the few ulp of a 30 m/s^2 compensation. */
static void test_off_axis_points_leave_the_lever(void **state)
{
    (void)state;
    const vec3_t pa = {0.03f, -0.01f, -D_A}, pb = {0.05f, 0.02f, -D_B};
    two_point_gravity_t gravity;
    assert_true(two_point_gravity_init(&gravity, pa, pb));
    /* 11/6 * 0.03 - 5/6 * 0.05 = 0.0133..., 11/6 * -0.01 - 5/6 * 0.02 = -0.035 */
    assert_near(gravity.lever_m.x, 0.04f / 3.0f, 2e-8f);
    assert_near(gravity.lever_m.y, -0.035f, 2e-8f);
    assert_true(gravity.lever_m.z == 0.0f);
    test_rng_t rng = test_rng_seeded(77);
    for (int n = 0; n < 2000; n++) {
        quat_t attitude = test_random_quat(&rng);
        vec3_t w = test_random_vec3(&rng, -6.0f, 6.0f),
               alpha = test_random_vec3(&rng, -60.0f, 60.0f);
        vec3_t f[2];
        const vec3_t p[2] = {pa, pb};
        for (int i = 0; i < 2; i++) {
            /* f = alpha x p + w x (w x p) + R^T [0, 0, g], in double. */
            double px = (double)p[i].x, py = (double)p[i].y, pz = (double)p[i].z;
            double wx = (double)w.x, wy = (double)w.y, wz = (double)w.z;
            double ax = (double)alpha.x, ay = (double)alpha.y, az = (double)alpha.z;
            double cx = wy * pz - wz * py, cy = wz * px - wx * pz, cz = wx * py - wy * px;
            double dyn[3] = {ay * pz - az * py + (wy * cz - wz * cy),
                             az * px - ax * pz + (wz * cx - wx * cz),
                             ax * py - ay * px + (wx * cy - wy * cx)};
            vec3_t g = quat_rotate_inverse(attitude, (vec3_t){0.0f, 0.0f, G});
            f[i] = (vec3_t){(float)(dyn[0] + (double)g.x), (float)(dyn[1] + (double)g.y),
                            (float)(dyn[2] + (double)g.z)};
        }
        vec3_t estimate = vec3_sub(two_point_gravity(&gravity, f[0], f[1]),
                                   two_point_lever_acceleration(gravity.lever_m, w, alpha));
        vec3_t truth = quat_rotate_inverse(attitude, (vec3_t){0.0f, 0.0f, G});
        assert_vec3_near(estimate, truth, 1e-4f);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_off_axis_points_leave_the_lever),
        cmocka_unit_test(test_init_weights),
        cmocka_unit_test(test_init_refuses_coincident_points),
        cmocka_unit_test(test_exact_on_synthetic_truth),
        cmocka_unit_test(test_printed_uncrossed_form_fails),
        cmocka_unit_test(test_static_arm_reads_gravity),
        cmocka_unit_test(test_linear_in_inputs),
        cmocka_unit_test(test_noise_gain_measured),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
