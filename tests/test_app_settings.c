/* The persistent settings: defaults, every validation path, the parameter API a
 * configuration request uses. */
#include "test_support.h"

#include <math.h>

#include "app_settings.h"
#include "can_bus_budget.h"

static app_settings_t defaults(void)
{
    app_settings_t settings;
    app_settings_default(&settings);
    return settings;
}

static void test_defaults_are_the_reference_board(void **state)
{
    (void)state;
    app_settings_t s = defaults();
    assert_int_equal(app_settings_validate(&s), APP_SETTINGS_OK);
    assert_true(s.upper_arm_m == 0.30f && s.forearm_m == 0.27f);
    assert_true(s.accel_a_m.z == -0.10f && s.accel_b_m.z == -0.22f);
    assert_true(s.accel_a_m.x == 0.0f && s.accel_a_m.y == 0.0f);
    assert_true(s.shoulder_m.x == 0.0f && s.shoulder_m.y == 0.0f && s.shoulder_m.z == 0.0f);
    assert_true(s.mount.w == 1.0f && s.mount.x == 0.0f && s.mount.y == 0.0f && s.mount.z == 0.0f);
    assert_int_equal(s.posture_rate_hz, 100);
    assert_int_equal(s.status_rate_hz, 10);
    assert_int_equal(s.pose_stale_ms, 20);
    assert_int_equal(s.pose_fault_ms, 500);
    estimator_config_t estimator;
    sensor_frontend_config_t frontend;
    app_settings_apply(&s, &estimator, &frontend);
    assert_int_equal(estimator_config_validate(&estimator), ESTIMATOR_OK);
    assert_int_equal(sensor_frontend_config_validate(&frontend), SENSOR_FRONTEND_OK);
    assert_true(estimator.upper_arm_m == s.upper_arm_m && estimator.accel_b_m.z == s.accel_b_m.z &&
                estimator.accel_b_m.x == 0.0f && estimator.accel_b_m.y == 0.0f);
    assert_memory_equal(&frontend.gyro, &s.gyro, sizeof s.gyro);
}

static void test_validation(void **state)
{
    (void)state;
    assert_int_equal(app_settings_validate(NULL), APP_SETTINGS_ERROR_NULL);
    app_settings_t s = defaults();
    s.upper_arm_m = 0.0f;
    assert_int_equal(app_settings_validate(&s), APP_SETTINGS_ERROR_GEOMETRY);
    s = defaults();
    s.accel_b_m = s.accel_a_m;
    assert_int_equal(app_settings_validate(&s), APP_SETTINGS_ERROR_GEOMETRY);
    s = defaults();
    s.handle_offset.w = NAN;
    assert_int_equal(app_settings_validate(&s), APP_SETTINGS_ERROR_GEOMETRY);
    s = defaults();
    s.accel_a.scale[1] = 0.0f;
    assert_int_equal(app_settings_validate(&s), APP_SETTINGS_ERROR_CALIBRATION);
    s = defaults();
    s.gyro.alignment[2][2] = 0.0f; /* singular */
    assert_int_equal(app_settings_validate(&s), APP_SETTINGS_ERROR_CALIBRATION);
    const uint32_t bad_posture_rates[] = {0u, 3u, 300u, 1000u};
    for (size_t i = 0; i < sizeof bad_posture_rates / sizeof bad_posture_rates[0]; i++) {
        s = defaults();
        s.posture_rate_hz = bad_posture_rates[i];
        assert_int_equal(app_settings_validate(&s), APP_SETTINGS_ERROR_RATE);
    }
    s = defaults();
    s.status_rate_hz = 200u; /* divides 1000, above the status bound */
    assert_int_equal(app_settings_validate(&s), APP_SETTINGS_ERROR_RATE);
    s = defaults();
    s.pose_fault_ms = s.pose_stale_ms;
    assert_int_equal(app_settings_validate(&s), APP_SETTINGS_ERROR_TIMEOUT);
    s = defaults();
    s.pose_stale_ms = 0u;
    assert_int_equal(app_settings_validate(&s), APP_SETTINGS_ERROR_TIMEOUT);
    s = defaults();
    s.pose_fault_ms = APP_MAX_POSE_FAULT_MS + 1u;
    assert_int_equal(app_settings_validate(&s), APP_SETTINGS_ERROR_TIMEOUT);
}

/* The output rates are bounded by the CAN bus budget: every accepted pair of rates fits,
 * and at the default status rate the highest accepted posture rate is the highest divisor
 * of the frame rate below the budget's bound. */
static void test_rates_follow_the_bus_budget(void **state)
{
    (void)state;
    app_settings_t s = defaults();
    uint32_t highest = 0;
    for (uint32_t status = 1; status <= APP_MAX_STATUS_RATE_HZ; status++) {
        for (uint32_t posture = 1; posture <= APP_FRAME_RATE_HZ; posture++) {
            s.status_rate_hz = status;
            s.posture_rate_hz = posture;
            if (app_settings_validate(&s) != APP_SETTINGS_OK) {
                continue;
            }
            assert_true(CAN_BUS_LOAD_BITS_PER_S(posture, status) <= CAN_BUS_BUDGET_BITS_PER_S);
            if (status == 10u) {
                highest = posture;
            }
        }
    }
    assert_int_equal(highest, 250); /* 1000 / 4; the next divisor, 500, is above 290 */
    assert_true(highest <= CAN_MAX_POSTURE_RATE_HZ);
}

static void test_parameters(void **state)
{
    (void)state;
    app_settings_t s = defaults();
    float value = 0.0f;
    assert_int_equal(app_settings_get(&s, APP_PARAMETER_FOREARM_M, &value), APP_SETTINGS_OK);
    assert_true(value == 0.27f);
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_FOREARM_M, 0.25f), APP_SETTINGS_OK);
    assert_true(s.forearm_m == 0.25f);
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_POSTURE_RATE_HZ, 200.0f), APP_SETTINGS_OK);
    assert_int_equal(s.posture_rate_hz, 200);
    assert_int_equal(app_settings_get(&s, APP_PARAMETER_POSTURE_RATE_HZ, &value), APP_SETTINGS_OK);
    assert_true(value == 200.0f);

    /* Refusals leave the settings exactly as they were. */
    app_settings_t before = s;
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_UPPER_ARM_M, -0.3f),
                     APP_SETTINGS_ERROR_GEOMETRY);
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_ACCEL_B_M, NAN),
                     APP_SETTINGS_ERROR_GEOMETRY);
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_STATUS_RATE_HZ, 12.5f),
                     APP_SETTINGS_ERROR_NOT_INTEGER);
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_STATUS_RATE_HZ, -10.0f),
                     APP_SETTINGS_ERROR_NOT_INTEGER);
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_POSE_FAULT_MS, INFINITY),
                     APP_SETTINGS_ERROR_NOT_INTEGER);
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_POSE_FAULT_MS, 10.0f),
                     APP_SETTINGS_ERROR_TIMEOUT);
    assert_int_equal(app_settings_set(&s, 0u, 1.0f), APP_SETTINGS_ERROR_UNKNOWN_PARAMETER);
    assert_int_equal(app_settings_set(&s, 21u, 1.0f), APP_SETTINGS_ERROR_UNKNOWN_PARAMETER);
    assert_int_equal(app_settings_get(&s, 21u, &value), APP_SETTINGS_ERROR_UNKNOWN_PARAMETER);
    assert_memory_equal(&s, &before, sizeof s);
    assert_string_equal(app_settings_error_string(APP_SETTINGS_ERROR_TIMEOUT),
                        "pose timeouts out of range (need 1 <= stale < fault)");
}

/* The calibration's geometry, one component per parameter. */
static void test_geometry_parameters(void **state)
{
    (void)state;
    app_settings_t s = defaults();
    float value = 1.0f;
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_SHOULDER_X_M, 0.02f), APP_SETTINGS_OK);
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_SHOULDER_Y_M, -0.35f), APP_SETTINGS_OK);
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_SHOULDER_Z_M, 0.1f), APP_SETTINGS_OK);
    assert_true(s.shoulder_m.x == 0.02f && s.shoulder_m.y == -0.35f && s.shoulder_m.z == 0.1f);
    assert_int_equal(app_settings_get(&s, APP_PARAMETER_SHOULDER_Y_M, &value), APP_SETTINGS_OK);
    assert_true(value == -0.35f);

    /* Positions off the axis; the distance parameter reads the depth along it. */
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_ACCEL_A_X_M, 0.012f), APP_SETTINGS_OK);
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_ACCEL_A_Z_M, -0.11f), APP_SETTINGS_OK);
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_ACCEL_B_Y_M, -0.01f), APP_SETTINGS_OK);
    assert_true(s.accel_a_m.x == 0.012f && s.accel_a_m.z == -0.11f && s.accel_b_m.y == -0.01f);
    assert_int_equal(app_settings_get(&s, APP_PARAMETER_ACCEL_A_M, &value), APP_SETTINGS_OK);
    assert_true(value == 0.11f);
    assert_int_equal(app_settings_get(&s, APP_PARAMETER_ACCEL_A_X_M, &value), APP_SETTINGS_OK);
    assert_true(value == 0.012f);
    /* A distance puts the point back on the axis. */
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_ACCEL_A_M, 0.1f), APP_SETTINGS_OK);
    assert_true(s.accel_a_m.x == 0.0f && s.accel_a_m.y == 0.0f && s.accel_a_m.z == -0.1f);
    /* The estimator's rules hold for every component: B past the elbow is refused. */
    app_settings_t before = s;
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_ACCEL_B_Z_M, -0.5f),
                     APP_SETTINGS_ERROR_GEOMETRY);
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_SHOULDER_X_M, NAN),
                     APP_SETTINGS_ERROR_GEOMETRY);
    assert_memory_equal(&s, &before, sizeof s);

    /* The mount by its vector part: each write leaves a unit quaternion with q0 >= 0. */
    const float h = 0.5f;
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_MOUNT_Q1, h), APP_SETTINGS_OK);
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_MOUNT_Q3, -h), APP_SETTINGS_OK);
    assert_true(s.mount.x == h && s.mount.y == 0.0f && s.mount.z == -h);
    assert_float_equal(s.mount.w, sqrtf(0.5f), 1e-7f);
    assert_int_equal(app_settings_get(&s, APP_PARAMETER_MOUNT_Q3, &value), APP_SETTINGS_OK);
    assert_true(value == -h);
    /* |v| > 1 is no rotation. */
    before = s;
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_MOUNT_Q2, 0.9f),
                     APP_SETTINGS_ERROR_GEOMETRY);
    assert_int_equal(app_settings_set(&s, APP_PARAMETER_MOUNT_Q2, NAN),
                     APP_SETTINGS_ERROR_GEOMETRY);
    assert_memory_equal(&s, &before, sizeof s);
    /* A stored mount with q0 < 0 reads as the same rotation with q0 >= 0. */
    s.mount = (quat_t){-s.mount.w, -s.mount.x, -s.mount.y, -s.mount.z};
    assert_int_equal(app_settings_get(&s, APP_PARAMETER_MOUNT_Q1, &value), APP_SETTINGS_OK);
    assert_true(value == h);

    /* The settings feed the estimator's configuration, and back. */
    estimator_config_t config;
    app_settings_apply(&s, &config, NULL);
    assert_true(config.shoulder_m.y == -0.35f && config.mount.z == s.mount.z &&
                config.accel_b_m.y == -0.01f);
    app_settings_t back = defaults();
    app_settings_take_geometry(&back, &config);
    assert_memory_equal(&back.shoulder_m, &s.shoulder_m, sizeof s.shoulder_m);
    assert_memory_equal(&back.mount, &s.mount, sizeof s.mount);
    assert_memory_equal(&back.accel_b_m, &s.accel_b_m, sizeof s.accel_b_m);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults_are_the_reference_board),
        cmocka_unit_test(test_validation),
        cmocka_unit_test(test_rates_follow_the_bus_budget),
        cmocka_unit_test(test_geometry_parameters),
        cmocka_unit_test(test_parameters),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
