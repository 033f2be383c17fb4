/* Inversion of a first-order sensor output filter (docs/method.md, "beyond the paper").
 *
 * The forward filter is simulated exactly in double: with the input held over a sample,
 * y_k = a y_{k-1} + (1 - a) x_k, a = exp(-dt/tau), tau = 1/(2 pi fc). The float outputs fed
 * to the inverse carry half an ulp each, so the recovered input carries about
 * gain * (1 + a) * ulp(|y|) with gain = 1/(1 - a) (3.7 for 50 Hz at 1 kHz), plus the float
 * arithmetic of a and the combination: tolerances below are 8 * gain * 1.2e-7 * max|y|. */
#include "test_support.h"

#include <math.h>

#include "armpose/sensor_filter.h"

#define TWO_PI_D 6.28318530717958647692

typedef struct {
    double y[3];
} forward_filter_t;

static vec3_t forward_step(forward_filter_t *f, vec3_t x, double corner_hz, double dt)
{
    double a = exp(-dt * TWO_PI_D * corner_hz);
    f->y[0] = a * f->y[0] + (1.0 - a) * (double)x.x;
    f->y[1] = a * f->y[1] + (1.0 - a) * (double)x.y;
    f->y[2] = a * f->y[2] + (1.0 - a) * (double)x.z;
    return (vec3_t){(float)f->y[0], (float)f->y[1], (float)f->y[2]};
}

/* An arbitrary input: steps, a sine and noise, up to ~20 in magnitude. */
static vec3_t input_at(test_rng_t *rng, int k)
{
    float step = (k / 37) % 2 ? 8.0f : -5.0f;
    float sine = 6.0f * sinf(0.05f * (float)k);
    return (vec3_t){step + test_uniform(rng, -3.0f, 3.0f), sine + test_uniform(rng, -3.0f, 3.0f),
                    step - sine};
}

static float tolerance(double corner_hz, double dt, float max_abs)
{
    double gain = 1.0 / (1.0 - exp(-dt * TWO_PI_D * corner_hz));
    return (float)(8.0 * gain * 1.2e-7 * (double)max_abs);
}

static void run_recovery(double corner_hz, double dt, uint64_t seed)
{
    sensor_filter_inverse_t filter;
    sensor_filter_inverse_init(&filter, (float)corner_hz);
    test_rng_t rng = test_rng_seeded(seed);
    forward_filter_t forward;
    vec3_t x0 = input_at(&rng, 0);
    /* Start at rest on the first input, which therefore is also the first output. */
    forward.y[0] = (double)x0.x;
    forward.y[1] = (double)x0.y;
    forward.y[2] = (double)x0.z;
    vec3_t first = sensor_filter_inverse_apply(&filter, x0, (float)dt);
    assert_vec3_near(first, x0, 0.0f);
    float tol = tolerance(corner_hz, dt, 21.0f);
    for (int k = 1; k < 3000; k++) {
        vec3_t x = input_at(&rng, k);
        vec3_t y = forward_step(&forward, x, corner_hz, dt);
        vec3_t recovered = sensor_filter_inverse_apply(&filter, y, (float)dt);
        assert_vec3_near(recovered, x, tol);
    }
}

static void test_recovers_input_50hz_at_1khz(void **state)
{
    (void)state;
    run_recovery(50.0, 1e-3, 501);
}

static void test_recovers_input_40hz_at_1khz(void **state)
{
    (void)state;
    run_recovery(40.0, 1e-3, 502);
}

static void test_recovers_input_at_high_gain(void **state)
{
    (void)state;
    /* 200 Hz corner at 10 kHz... and 5 Hz at 1 kHz: gain 8.5 and 32. */
    run_recovery(200.0, 1e-4, 503);
    run_recovery(5.0, 1e-3, 504);
}

static void test_filtered_output_is_not_the_input(void **state)
{
    (void)state;
    /* The forward filter does lag (so the recovery test is not vacuous): after a step of 10
     * the filtered output has only reached 1 - a = 27% of it. */
    forward_filter_t forward = {{0.0, 0.0, 0.0}};
    vec3_t y = forward_step(&forward, (vec3_t){10.0f, 10.0f, 10.0f}, 50.0, 1e-3);
    assert_near(y.x, (float)(10.0 * (1.0 - exp(-TWO_PI_D * 50.0 * 1e-3))), 1e-6f);
    assert_true(y.x < 3.0f);
    /* The inverse restores the step in one sample. */
    sensor_filter_inverse_t filter;
    sensor_filter_inverse_init(&filter, 50.0f);
    (void)sensor_filter_inverse_apply(&filter, (vec3_t){0.0f, 0.0f, 0.0f}, 1e-3f);
    assert_vec3_near(sensor_filter_inverse_apply(&filter, y, 1e-3f),
                     ((vec3_t){10.0f, 10.0f, 10.0f}), tolerance(50.0, 1e-3, 10.0f));
}

static void test_corner_zero_passes_through(void **state)
{
    (void)state;
    const float corners[] = {0.0f, -3.0f};
    for (int c = 0; c < 2; c++) {
        sensor_filter_inverse_t filter;
        sensor_filter_inverse_init(&filter, corners[c]);
        assert_true(filter.time_constant_s == 0.0f);
        test_rng_t rng = test_rng_seeded(505);
        for (int k = 0; k < 100; k++) {
            vec3_t v = test_random_vec3(&rng, -100.0f, 100.0f);
            /* Bit-exact. */
            assert_vec3_near(sensor_filter_inverse_apply(&filter, v, 1e-3f), v, 0.0f);
        }
    }
}

static void test_time_constant(void **state)
{
    (void)state;
    sensor_filter_inverse_t filter;
    sensor_filter_inverse_init(&filter, 50.0f);
    /* tau = 1/(2 pi 50) = 3.1831 ms, a few ulp. */
    assert_near(filter.time_constant_s, (float)(1.0 / (TWO_PI_D * 50.0)), 1e-9f);
}

static void test_first_sample_passes_through(void **state)
{
    (void)state;
    sensor_filter_inverse_t filter;
    sensor_filter_inverse_init(&filter, 50.0f);
    vec3_t v = {3.0f, -9.81f, 0.25f};
    assert_vec3_near(sensor_filter_inverse_apply(&filter, v, 1e-3f), v, 0.0f);
    /* The second sample is inverted: a constant stays constant (to a few ulp times gain). */
    assert_vec3_near(sensor_filter_inverse_apply(&filter, v, 1e-3f), v, tolerance(50, 1e-3, 10));
    vec3_t w = {-1.0f, 2.0f, 4.0f};
    vec3_t inverted = sensor_filter_inverse_apply(&filter, w, 1e-3f);
    /* Not a pass-through any more: (w - a v) / (1 - a). */
    double a = exp(-1e-3 * TWO_PI_D * 50.0);
    assert_near(inverted.x, (float)(((double)w.x - a * (double)v.x) / (1.0 - a)), 1e-5f);
    /* After a reset the next sample passes through again. */
    sensor_filter_inverse_reset(&filter);
    assert_vec3_near(sensor_filter_inverse_apply(&filter, w, 1e-3f), w, 0.0f);
}

static void test_change_of_dt_recomputes(void **state)
{
    (void)state;
    /* A jittery sample period: dt from a short list, repeating some values and changing
     * others, the forward filter using the true dt of each sample. */
    const double dts[] = {1e-3, 1e-3, 2e-3, 2e-3, 5e-4, 1e-3, 3e-3, 1e-3, 1e-3, 7e-4};
    sensor_filter_inverse_t filter;
    sensor_filter_inverse_init(&filter, 50.0f);
    test_rng_t rng = test_rng_seeded(506);
    forward_filter_t forward;
    vec3_t x0 = input_at(&rng, 0);
    forward.y[0] = (double)x0.x;
    forward.y[1] = (double)x0.y;
    forward.y[2] = (double)x0.z;
    (void)sensor_filter_inverse_apply(&filter, x0, 1e-3f);
    for (int k = 1; k < 2000; k++) {
        double dt = dts[(k * 7) % 10];
        vec3_t x = input_at(&rng, k);
        vec3_t y = forward_step(&forward, x, 50.0, dt);
        vec3_t recovered = sensor_filter_inverse_apply(&filter, y, (float)dt);
        /* The worst gain is at the shortest dt, 5e-4. */
        assert_vec3_near(recovered, x, tolerance(50.0, 5e-4, 21.0f));
        /* The cached coefficients are those of this dt (a few ulp of values ~1; the gain
         * carries gain^2 times that through 1/(1 - a)). */
        assert_true(filter.cached_dt_s == (float)dt);
        double a = exp(-(double)(float)dt / (double)filter.time_constant_s);
        assert_near(filter.decay, (float)a, 3e-7f);
        assert_near(filter.gain, (float)(1.0 / (1.0 - a)), (float)(4e-7 / ((1.0 - a) * (1.0 - a))));
    }
}

static void test_non_positive_dt_passes_through(void **state)
{
    (void)state;
    /* dt <= 0 (a repeated timestamp) cannot be inverted: the measurement passes through and
     * becomes the history for the next sample. */
    sensor_filter_inverse_t filter;
    sensor_filter_inverse_init(&filter, 50.0f);
    vec3_t a = {1.0f, 2.0f, 3.0f}, b = {4.0f, 5.0f, 6.0f};
    (void)sensor_filter_inverse_apply(&filter, a, 1e-3f);
    assert_vec3_near(sensor_filter_inverse_apply(&filter, b, 0.0f), b, 0.0f);
    assert_vec3_near(sensor_filter_inverse_apply(&filter, b, -1e-3f), b, 0.0f);
    /* History is b: a constant b inverts to b. */
    assert_vec3_near(sensor_filter_inverse_apply(&filter, b, 1e-3f), b, tolerance(50, 1e-3, 6));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_recovers_input_50hz_at_1khz),
        cmocka_unit_test(test_recovers_input_40hz_at_1khz),
        cmocka_unit_test(test_recovers_input_at_high_gain),
        cmocka_unit_test(test_filtered_output_is_not_the_input),
        cmocka_unit_test(test_corner_zero_passes_through),
        cmocka_unit_test(test_time_constant),
        cmocka_unit_test(test_first_sample_passes_through),
        cmocka_unit_test(test_change_of_dt_recomputes),
        cmocka_unit_test(test_non_positive_dt_passes_through),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
