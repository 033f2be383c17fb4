/* Calibration collection: windows, what breaks them, the store's bound, and the verdicts
 * that need no fit. The fit's accuracy is held to the targets on simulated patients
 * by tests/python/test_calibration.py.
 *
 * Filters are disabled here (0 Hz) so that the windows' means are the inputs' exactly;
 * constant inputs make every mean exact in float (a sum of n equal values divided by n). */
#include "test_support.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "armpose/calibration.h"

static calibration_t *calibration;

static int setup(void **state)
{
    (void)state;
    calibration = malloc(sizeof *calibration);
    return calibration == NULL;
}

static int teardown(void **state)
{
    (void)state;
    free(calibration);
    return 0;
}

static estimator_config_t unfiltered(void)
{
    estimator_config_t config;
    estimator_config_default(&config);
    config.accel_filter_hz = 0.0f;
    config.gyro_filter_hz = 0.0f;
    return config;
}

static estimator_sample_t resting(void)
{
    estimator_sample_t s;
    memset(&s, 0, sizeof s);
    s.dt_s = 1e-3f;
    s.gyro_radps = (vec3_t){0.01f, -0.02f, 0.03f};
    s.accel_a_mps2 = (vec3_t){0.5f, 0.25f, 9.75f};
    s.accel_b_mps2 = (vec3_t){0.25f, 0.5f, 9.5f};
    s.wrist_m = (vec3_t){0.25f, 0.125f, -0.375f};
    s.hand = (quat_t){1.0f, 0.0f, 0.0f, 0.0f};
    return s;
}

static void start(void)
{
    estimator_config_t config = unfiltered();
    assert_int_equal(calibration_initialise(calibration, &config), ESTIMATOR_OK);
}

static void add(const estimator_sample_t *s, uint32_t count)
{
    uint32_t i;
    for (i = 0; i < count; i++) {
        assert_true(calibration_add(calibration, s));
    }
}

static void test_initialise_checks_its_arguments(void **state)
{
    (void)state;
    estimator_config_t config = unfiltered();
    assert_int_equal(calibration_initialise(NULL, &config), ESTIMATOR_ERROR_NULL);
    assert_int_equal(calibration_initialise(calibration, NULL), ESTIMATOR_ERROR_NULL);
    config.upper_arm_m = 2.0f;
    assert_int_equal(calibration_initialise(calibration, &config), ESTIMATOR_ERROR_GEOMETRY);
    assert_false(calibration_add(NULL, NULL));
}

/* 50 samples of 1 ms make one window; the first sample only primes (its interval is
 * unknown), so 51 samples close the first. */
static void test_windows_hold_exact_means(void **state)
{
    (void)state;
    estimator_sample_t s = resting();
    start();
    add(&s, 51);
    assert_int_equal(calibration->window_count, 1);
    const calibration_window_t *w = &calibration->windows[0];
    assert_false(w->follows_previous);
    assert_near(w->duration_s, 0.05f, 2e-7f);
    assert_true(w->wrist_m.x == s.wrist_m.x && w->wrist_m.y == s.wrist_m.y &&
                w->wrist_m.z == s.wrist_m.z);
    assert_true(w->accel_a_mps2.z == s.accel_a_mps2.z && w->accel_b_mps2.x == s.accel_b_mps2.x);
    /* 50 ms of a constant rate: the rotation is rate * 50 ms to float rounding. */
    assert_near(w->rotation_rad.x, 0.01f * 0.05f, 1e-8f);
    assert_near(w->rotation_rad.y, -0.02f * 0.05f, 1e-8f);
    assert_near(w->rotation_rad.z, 0.03f * 0.05f, 1e-8f);
    add(&s, 50);
    assert_int_equal(calibration->window_count, 2);
    assert_true(calibration->windows[1].follows_previous);
    assert_int_equal(calibration->samples_used, 100);
    assert_near(calibration_collected_s(calibration), 0.1f, 1e-6f);
}

static void test_unusable_samples_break_the_window(void **state)
{
    (void)state;
    estimator_sample_t s = resting();
    const estimator_sample_t good = s;
    estimator_sample_t bad[6];
    size_t i;
    for (i = 0; i < 6; i++) {
        bad[i] = good;
    }
    bad[0].wrist_m.x = NAN;
    bad[1].accel_a_mps2.y = INFINITY;
    bad[2].sensor_flags = ESTIMATOR_INPUT_POSE_STALE;
    bad[3].gyro_radps.z = 100.0f; /* beyond the gyro's range */
    bad[4].dt_s = 1.0f;           /* a gap longer than max_gap_s */
    bad[5].dt_s = 1e-5f;          /* closer than ESTIMATOR_MIN_DT_S */
    for (i = 0; i < 6; i++) {
        start();
        add(&s, 30);
        assert_false(calibration_add(calibration, &bad[i]));
        /* The 29 collected samples are dropped; the run restarts at the next sample. */
        add(&s, 51);
        assert_int_equal(calibration->window_count, 1);
        assert_false(calibration->windows[0].follows_previous);
        assert_int_equal(calibration->samples_used, 50);
    }
}

static void test_a_full_store_drops_and_says_so(void **state)
{
    (void)state;
    estimator_sample_t s = resting();
    calibration_result_t result;
    start();
    add(&s, 1u + 50u * CALIBRATION_CAPACITY);
    assert_int_equal(calibration->window_count, CALIBRATION_CAPACITY);
    assert_false(calibration_add(calibration, &s));
    assert_int_equal(calibration->samples_dropped, 1);
    /* A resting arm shows nothing of the geometry: the verdict is poor, for the reasons a
     * person can act on, and the truncation is reported. */
    calibration_solve(calibration, &result);
    assert_true((result.reasons & CALIBRATION_TRUNCATED) != 0u);
    assert_false(calibration_good(&result));
    assert_int_equal(result.samples_used, 50u * CALIBRATION_CAPACITY);
}

static void test_too_little_movement_is_poor_without_a_fit(void **state)
{
    (void)state;
    estimator_sample_t s = resting();
    calibration_result_t result;
    start();
    add(&s, 1u + 50u * 200u); /* 10 s */
    calibration_solve(calibration, &result);
    assert_int_equal(result.reasons, CALIBRATION_TOO_SHORT);
    assert_int_equal(result.iterations, 0);
    assert_false(calibration_good(&result));
    /* The nominal configuration comes back, with no claim of knowing it. */
    assert_true(result.value.upper_arm_m == calibration->nominal.upper_arm_m);
    assert_true(isinf(result.uncertainty.upper_arm_m));
}

static void test_good_ignores_only_truncation(void **state)
{
    (void)state;
    calibration_result_t result;
    memset(&result, 0, sizeof result);
    assert_true(calibration_good(&result));
    result.reasons = CALIBRATION_TRUNCATED;
    assert_true(calibration_good(&result));
    result.reasons |= CALIBRATION_WEAK_FOREARM;
    assert_false(calibration_good(&result));
    assert_false(calibration_good(NULL));
}

static void test_every_reason_has_a_text(void **state)
{
    (void)state;
    uint32_t bit;
    for (bit = 0; bit < CALIBRATION_REASON_COUNT; bit++) {
        assert_string_not_equal(calibration_reason_text(1u << bit), "unknown reason");
    }
    assert_string_equal(calibration_reason_text(1u << CALIBRATION_REASON_COUNT), "unknown reason");
}

static void test_apply_sets_the_geometry_only(void **state)
{
    (void)state;
    estimator_config_t config = unfiltered(), before;
    calibration_parameters_t p;
    memset(&p, 0, sizeof p);
    p.upper_arm_m = 0.31f;
    p.forearm_m = 0.26f;
    p.shoulder_m = (vec3_t){0.01f, 0.02f, 0.03f};
    p.mount = (quat_t){0.0f, 1.0f, 0.0f, 0.0f};
    p.accel_a_m = (vec3_t){0.01f, 0.0f, -0.1f};
    p.accel_b_m = (vec3_t){0.01f, 0.0f, -0.22f};
    p.gyro_bias_radps = (vec3_t){0.5f, 0.5f, 0.5f};
    before = config;
    calibration_apply(&p, &config);
    assert_true(config.upper_arm_m == 0.31f && config.forearm_m == 0.26f);
    assert_true(config.shoulder_m.z == 0.03f && config.mount.x == 1.0f);
    assert_true(config.accel_a_m.x == 0.01f && config.accel_b_m.z == -0.22f);
    /* The bias is the filter's to track: a session's bias is not the next one's. */
    config.upper_arm_m = before.upper_arm_m;
    config.forearm_m = before.forearm_m;
    config.shoulder_m = before.shoulder_m;
    config.mount = before.mount;
    config.accel_a_m = before.accel_a_m;
    config.accel_b_m = before.accel_b_m;
    assert_memory_equal(&config, &before, sizeof config);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_initialise_checks_its_arguments),
        cmocka_unit_test(test_windows_hold_exact_means),
        cmocka_unit_test(test_unusable_samples_break_the_window),
        cmocka_unit_test(test_a_full_store_drops_and_says_so),
        cmocka_unit_test(test_too_little_movement_is_poor_without_a_fit),
        cmocka_unit_test(test_good_ignores_only_truncation),
        cmocka_unit_test(test_every_reason_has_a_text),
        cmocka_unit_test(test_apply_sets_the_geometry_only),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
