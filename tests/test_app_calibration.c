/* The board's calibration state machine (app_calibration.h): starting and its durations,
 * collecting the estimator's samples, finishing early, the fit with its tick, accepting
 * (only a good result, only geometry the settings take) and rejecting (nothing changes). */
#include "test_support.h"

#include <math.h>
#include <string.h>

#include "adc_encode.h"
#include "app_calibration.h"

#define DEG 0.01745329251994329577f

static calibration_t store; /* ~70 KiB: not on the stack */

static const float resting_theta[7] = {20.0f * DEG, 45.0f * DEG, 10.0f * DEG, 5.0f * DEG,
                                       10.0f * DEG, 40.0f * DEG, -10.0f * DEG};

static app_settings_t defaults(void)
{
    app_settings_t settings;
    app_settings_default(&settings);
    return settings;
}

static estimator_sample_t resting_sample(void)
{
    estimator_sample_t sample = test_resting_arm(resting_theta).reading;
    sample.dt_s = 0.001f;
    return sample;
}

static void add_samples(app_calibration_t *c, uint32_t count)
{
    estimator_sample_t sample = resting_sample();
    for (uint32_t i = 0; i < count; i++) {
        app_calibration_add(c, &sample);
    }
}

static void count_tick(void *context)
{
    ++*(uint32_t *)context;
}

static void test_without_a_store_everything_is_unavailable(void **state)
{
    (void)state;
    app_calibration_t c;
    app_calibration_init(&c, NULL);
    app_settings_t s = defaults();
    const app_settings_t before = s;
    assert_int_equal(app_calibration_start(&c, &s, 0.0f), APP_CALIBRATION_UNAVAILABLE);
    assert_int_equal(app_calibration_finish(&c), APP_CALIBRATION_UNAVAILABLE);
    assert_int_equal(app_calibration_accept(&c, &s), APP_CALIBRATION_UNAVAILABLE);
    assert_int_equal(app_calibration_reject(&c), APP_CALIBRATION_UNAVAILABLE);
    add_samples(&c, 10u);
    assert_int_equal(c.state, APP_CALIBRATION_IDLE);
    assert_true(app_calibration_collected_s(&c) == 0.0f);
    assert_memory_equal(&s, &before, sizeof s);
}

static void test_durations(void **state)
{
    (void)state;
    app_calibration_t c;
    app_calibration_init(&c, &store);
    app_settings_t s = defaults();
    const float bad[] = {29.9f, 64.01f, -60.0f, NAN, INFINITY};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        assert_int_equal(app_calibration_start(&c, &s, bad[i]), APP_CALIBRATION_BAD_DURATION);
        assert_int_equal(c.state, APP_CALIBRATION_IDLE);
    }
    assert_int_equal(app_calibration_start(&c, &s, 0.0f), APP_CALIBRATION_OK);
    assert_true(c.target_s == APP_CALIBRATION_DEFAULT_S && c.target_s == 60.0f);
    assert_int_equal(c.state, APP_CALIBRATION_COLLECTING);
    /* Once collecting, a second start is refused and the first keeps going. */
    assert_int_equal(app_calibration_start(&c, &s, 30.0f), APP_CALIBRATION_BUSY);
    assert_true(c.target_s == 60.0f);
    assert_int_equal(app_calibration_reject(&c), APP_CALIBRATION_OK);
    /* The edges: the fit's minimum and the store's capacity (1280 windows of 50 ms). */
    assert_int_equal(app_calibration_start(&c, &s, 30.0f), APP_CALIBRATION_OK);
    assert_int_equal(app_calibration_reject(&c), APP_CALIBRATION_OK);
    assert_int_equal(app_calibration_start(&c, &s, 64.0f), APP_CALIBRATION_OK);
    assert_true(APP_CALIBRATION_CAPACITY_S == 64.0f);
}

/* Samples count only while collecting; the target reached, the fit is due by itself. */
static void test_collection_reaches_its_target(void **state)
{
    (void)state;
    app_calibration_t c;
    app_calibration_init(&c, &store);
    app_settings_t s = defaults();
    add_samples(&c, 100u); /* idle: ignored */
    assert_int_equal(app_calibration_start(&c, &s, 30.0f), APP_CALIBRATION_OK);
    assert_true(app_calibration_collected_s(&c) == 0.0f);
    add_samples(&c, 10000u);
    assert_int_equal(c.state, APP_CALIBRATION_COLLECTING);
    assert_near(app_calibration_collected_s(&c), 10.0f, 0.06f);
    add_samples(&c, 20100u);
    assert_int_equal(c.state, APP_CALIBRATION_SOLVING);
    float collected = app_calibration_collected_s(&c);
    assert_true(collected >= 30.0f && collected < 30.2f);
    /* No more samples once the fit is due. */
    add_samples(&c, 1000u);
    assert_true(app_calibration_collected_s(&c) == collected);
    /* Nothing to start, finish or drop while solving. */
    assert_int_equal(app_calibration_start(&c, &s, 0.0f), APP_CALIBRATION_BUSY);
    assert_int_equal(app_calibration_finish(&c), APP_CALIBRATION_BUSY);
    assert_int_equal(app_calibration_reject(&c), APP_CALIBRATION_BUSY);

    uint32_t ticks = 0;
    app_calibration_solve(&c, count_tick, &ticks);
    assert_int_equal(c.state, APP_CALIBRATION_RESULT);
    assert_true(ticks > 0u);
    assert_true(c.result.windows_used > 0u);
    /* An arm that never moved shows none of its geometry: poor, and refused. */
    assert_false(app_calibration_result_good(&c));
    assert_true(c.result.reasons != 0u);
    app_settings_t after = s;
    assert_int_equal(app_calibration_accept(&c, &after), APP_CALIBRATION_POOR);
    assert_memory_equal(&after, &s, sizeof s);
    assert_int_equal(c.state, APP_CALIBRATION_RESULT);
    /* A solve outside SOLVING does nothing. */
    ticks = 0;
    app_calibration_solve(&c, count_tick, &ticks);
    assert_int_equal(ticks, 0);
    /* A new start drops the result on offer. */
    assert_int_equal(app_calibration_start(&c, &s, 0.0f), APP_CALIBRATION_OK);
    assert_int_equal(c.state, APP_CALIBRATION_COLLECTING);
    assert_true(app_calibration_collected_s(&c) == 0.0f);
}

static void test_finish_early_and_reject(void **state)
{
    (void)state;
    app_calibration_t c;
    app_calibration_init(&c, &store);
    app_settings_t s = defaults();
    assert_int_equal(app_calibration_finish(&c), APP_CALIBRATION_WRONG_STATE);
    assert_int_equal(app_calibration_accept(&c, &s), APP_CALIBRATION_WRONG_STATE);
    assert_int_equal(app_calibration_reject(&c), APP_CALIBRATION_OK); /* idle stays idle */
    assert_int_equal(app_calibration_start(&c, &s, 0.0f), APP_CALIBRATION_OK);
    add_samples(&c, 2000u);
    assert_int_equal(app_calibration_finish(&c), APP_CALIBRATION_OK);
    assert_int_equal(c.state, APP_CALIBRATION_SOLVING);
    app_calibration_solve(&c, NULL, NULL);
    assert_int_equal(c.state, APP_CALIBRATION_RESULT);
    assert_true(c.result.reasons & CALIBRATION_TOO_SHORT);
    assert_int_equal(app_calibration_reject(&c), APP_CALIBRATION_OK);
    assert_int_equal(c.state, APP_CALIBRATION_IDLE);
    assert_int_equal(app_calibration_accept(&c, &s), APP_CALIBRATION_WRONG_STATE);
    /* Rejecting a collection ends it. */
    assert_int_equal(app_calibration_start(&c, &s, 0.0f), APP_CALIBRATION_OK);
    add_samples(&c, 10u);
    assert_int_equal(app_calibration_reject(&c), APP_CALIBRATION_OK);
    add_samples(&c, 10u);
    assert_int_equal(c.state, APP_CALIBRATION_IDLE);
}

/* A good result (put in place here: a real one needs a minute of reaching, see
 * tests/python/test_board_calibration.py) replaces exactly the fitted geometry. */
static void test_accept_lays_the_geometry_over_the_settings(void **state)
{
    (void)state;
    app_calibration_t c;
    app_calibration_init(&c, &store);
    app_settings_t s = defaults();
    s.posture_rate_hz = 50u;
    s.handle_offset = (quat_t){0.0f, 1.0f, 0.0f, 0.0f};
    assert_int_equal(app_settings_validate(&s), APP_SETTINGS_OK);
    c.state = APP_CALIBRATION_RESULT;
    memset(&c.result, 0, sizeof c.result);
    const float h = 0.70710678f;
    c.result.value = (calibration_parameters_t){
        .upper_arm_m = 0.31f,
        .forearm_m = 0.29f,
        .shoulder_m = {0.02f, -0.06f, 0.04f},
        .mount = {h, 0.0f, 0.0f, h},
        .accel_a_m = {-0.03f, -0.007f, -0.13f},
        .accel_b_m = {-0.05f, -0.012f, -0.25f},
        .gyro_bias_radps = {0.03f, 0.0f, 0.0f},
    };
    c.result.reasons = CALIBRATION_TRUNCATED; /* still good */
    assert_true(app_calibration_result_good(&c));
    app_settings_t accepted = s;
    assert_int_equal(app_calibration_accept(&c, &accepted), APP_CALIBRATION_OK);
    assert_true(accepted.upper_arm_m == 0.31f && accepted.forearm_m == 0.29f);
    assert_memory_equal(&accepted.shoulder_m, &c.result.value.shoulder_m, sizeof(vec3_t));
    assert_memory_equal(&accepted.mount, &c.result.value.mount, sizeof(quat_t));
    assert_memory_equal(&accepted.accel_a_m, &c.result.value.accel_a_m, sizeof(vec3_t));
    assert_memory_equal(&accepted.accel_b_m, &c.result.value.accel_b_m, sizeof(vec3_t));
    /* Everything else as it was. */
    assert_int_equal(accepted.posture_rate_hz, 50);
    assert_memory_equal(&accepted.handle_offset, &s.handle_offset, sizeof(quat_t));
    assert_memory_equal(&accepted.gyro, &s.gyro, sizeof s.gyro);
    assert_int_equal(c.state, APP_CALIBRATION_RESULT); /* until the caller has stored it */

    /* Geometry the settings refuse, whatever the fit said: nothing changes. */
    c.result.value.upper_arm_m = 5.0f;
    app_settings_t refused = s;
    assert_int_equal(app_calibration_accept(&c, &refused), APP_CALIBRATION_POOR);
    assert_memory_equal(&refused, &s, sizeof s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_without_a_store_everything_is_unavailable),
        cmocka_unit_test(test_durations),
        cmocka_unit_test(test_collection_reaches_its_target),
        cmocka_unit_test(test_finish_early_and_reject),
        cmocka_unit_test(test_accept_lays_the_geometry_over_the_settings),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
