/* The board application's logic: states, robot-pose supervision, frame bookkeeping, output
 * scheduling and the count-level faults of the reference board (docs/method.md), on frames
 * encoded from a resting arm. */
#include "test_support.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "adc_encode.h"
#include "app.h"
#include "armpose/arm_kinematics.h"

#define DEG 0.01745329251994329577f

static const float resting_theta[7] = {20.0f * DEG, 45.0f * DEG, 10.0f * DEG, 5.0f * DEG,
                                       10.0f * DEG, 40.0f * DEG, -10.0f * DEG};

typedef struct {
    app_t app;
    app_step_result_t result;
    arm_pose_t pose;
    estimator_sample_t reading; /* what the sensors measure at rest */
    uint32_t sequence;
    uint64_t time_us;
    uint32_t postures;
    uint32_t statuses;
} fixture_t;

static int setup(void **state)
{
    fixture_t *f = calloc(1, sizeof *f);
    assert_non_null(f);
    app_settings_t settings;
    app_settings_default(&settings);
    assert_int_equal(app_init(&f->app, &settings), APP_OK);
    test_resting_arm_t arm = test_resting_arm(resting_theta);
    f->pose = arm.pose;
    f->reading = arm.reading;
    *state = f;
    return 0;
}

static int teardown(void **state)
{
    free(*state);
    return 0;
}

/* One 1 kHz frame of the resting arm; `sums` may be changed by `tamper` first. */
static void step_with(fixture_t *f, void (*tamper)(uint32_t *sums))
{
    hal_adc_frame_t frame = {.sequence = ++f->sequence, .time_us = f->time_us += 1000u};
    test_adc_encode(&f->reading, 4u, f->sequence & 1u, frame.sums);
    if (tamper != NULL) {
        tamper(frame.sums);
    }
    app_step(&f->app, &frame, &f->result);
    f->postures += f->result.publish_posture;
    f->statuses += f->result.publish_status;
}

static void send_pose(fixture_t *f)
{
    app_set_hand_pose(&f->app, f->pose.wrist_m, f->pose.qh, f->time_us);
}

/* n frames, a fresh robot pose before each. */
static void track(fixture_t *f, int n)
{
    for (int i = 0; i < n; i++) {
        send_pose(f);
        step_with(f, NULL);
    }
}

static void assert_result_finite(const app_step_result_t *r)
{
    const estimator_output_t *o = &r->output;
    const float values[] = {o->qs.w,
                            o->qs.x,
                            o->qs.y,
                            o->qs.z,
                            o->qw.w,
                            o->qw.x,
                            o->qw.y,
                            o->qw.z,
                            o->gyro_bias_radps.x,
                            o->gyro_bias_radps.y,
                            o->gyro_bias_radps.z};
    for (size_t i = 0; i < sizeof values / sizeof values[0]; i++) {
        assert_true(isfinite(values[i]));
    }
    for (int i = 0; i < 7; i++) {
        assert_true(isfinite(o->theta_rad[i]));
    }
}

static void test_boot_until_started(void **state)
{
    fixture_t *f = *state;
    send_pose(f);
    step_with(f, NULL);
    assert_int_equal(f->result.state, APP_STATE_BOOT);
    assert_false(f->result.estimated);
    assert_false(f->result.publish_status);
    app_start(&f->app);
    step_with(f, NULL);
    assert_int_equal(f->result.state, APP_STATE_INITIALISING);
    assert_true(f->result.estimated);
}

static void test_waits_for_the_robot_pose(void **state)
{
    fixture_t *f = *state;
    app_start(&f->app);
    for (int i = 0; i < 200; i++) {
        step_with(f, NULL);
        assert_int_equal(f->result.state, APP_STATE_WAITING_POSE);
        assert_false(f->result.estimated);
    }
    /* Status at 10 Hz and posture at 100 Hz from the first frame on. */
    assert_int_equal(f->statuses, 2);
    assert_int_equal(f->postures, 20);
}

static void test_initialises_then_tracks(void **state)
{
    fixture_t *f = *state;
    app_start(&f->app);
    track(f, 1);
    assert_int_equal(f->result.state, APP_STATE_INITIALISING);
    assert_true(f->result.estimated);
    /* settle_time_s = 1 s after the first fit. */
    track(f, 999);
    assert_int_equal(f->result.state, APP_STATE_INITIALISING);
    track(f, 2);
    assert_int_equal(f->result.state, APP_STATE_TRACKING);
    /* Frames 1, 11, ..., 1001 and 1, 101, ..., 1001. */
    assert_int_equal(f->postures, 101);
    assert_int_equal(f->statuses, 11);
    /* The resting posture within the ADC's resolution (~3 mm/s^2 per count sum: ~0.02 deg
     * of attitude) and the robot's exact pose. */
    for (int i = 0; i < 7; i++) {
        assert_near(f->result.output.theta_rad[i], resting_theta[i], 0.1f * DEG);
    }
    assert_int_equal(f->app.counters.frames, 1002);
    assert_int_equal(f->app.counters.frames_lost, 0);
    assert_int_equal(f->app.counters.samples_rejected, 0);
}

static void test_stale_pose_then_pose_lost_then_restart(void **state)
{
    fixture_t *f = *state;
    app_start(&f->app);
    track(f, 1500);
    assert_int_equal(f->result.state, APP_STATE_TRACKING);
    /* The pose stops (the last one arrived 1 ms before its frame). Stale after 20 ms:
     * gyro-only, still tracking. */
    int stale = 0;
    for (int i = 0; i < 499; i++) {
        step_with(f, NULL);
        assert_int_equal(f->result.state, APP_STATE_TRACKING);
        stale += (f->result.output.flags & ESTIMATOR_FLAG_POSE_STALE) != 0;
    }
    assert_int_equal(stale, 480); /* ages 2..500 ms, stale from 21 */
    assert_int_equal(f->app.counters.samples_pose_stale, 480);
    assert_true(f->result.output.flags & ESTIMATOR_FLAG_GYRO_ONLY);
    /* Beyond 500 ms: fault, the estimator stops, the output holds. */
    step_with(f, NULL);
    assert_int_equal(f->result.state, APP_STATE_FAULT);
    assert_int_equal(f->result.faults, APP_FAULT_POSE_LOST);
    assert_false(f->result.estimated);
    assert_int_equal(f->app.counters.pose_losses, 1);
    for (int i = 0; i < 100; i++) {
        step_with(f, NULL);
    }
    assert_int_equal(f->app.counters.pose_losses, 1);
    assert_result_finite(&f->result);
    /* The robot is back: a fresh start. */
    track(f, 1);
    assert_int_equal(f->result.state, APP_STATE_INITIALISING);
    assert_int_equal(f->result.faults, 0);
    assert_int_equal(f->app.counters.restarts, 1);
    track(f, 1001);
    assert_int_equal(f->result.state, APP_STATE_TRACKING);
}

static void test_lost_and_out_of_order_frames_are_counted(void **state)
{
    fixture_t *f = *state;
    app_start(&f->app);
    track(f, 10);
    f->sequence += 3; /* three frames the loop never took */
    f->time_us += 3000u;
    track(f, 1);
    assert_int_equal(f->app.counters.frames_lost, 3);
    assert_true(f->result.estimated);
    /* Frames the sampling chain dropped without numbering them show as a time gap. */
    f->time_us += 4000u;
    track(f, 1);
    assert_int_equal(f->app.counters.frames_lost, 3 + 4);
    /* A repeated sequence number, and one going back: dropped, counted, output held. */
    estimator_output_t before = f->result.output;
    f->sequence -= 1;
    f->time_us -= 1000u;
    send_pose(f);
    step_with(f, NULL);
    assert_false(f->result.estimated);
    assert_memory_equal(&f->result.output, &before, sizeof before);
    f->sequence -= 2;
    step_with(f, NULL);
    assert_int_equal(f->app.counters.frames_out_of_order, 2);
    assert_int_equal(f->app.counters.frames_lost, 7);
}

static void test_absurd_pose_is_rejected_and_counted(void **state)
{
    fixture_t *f = *state;
    app_start(&f->app);
    track(f, 10);
    app_set_hand_pose(&f->app, f->pose.wrist_m, (quat_t){2.0f, 0.0f, 0.0f, 0.0f}, f->time_us);
    step_with(f, NULL);
    assert_true(f->result.output.flags & ESTIMATOR_FLAG_INPUT_REJECTED);
    assert_int_equal(f->app.counters.samples_rejected, 1);
    track(f, 1);
    assert_false(f->result.output.flags & ESTIMATOR_FLAG_INPUT_REJECTED);
    /* A pose stamped before the one held is dropped. */
    app_set_hand_pose(&f->app, f->pose.wrist_m, f->pose.qh, f->time_us - 5000u);
    assert_int_equal(f->app.counters.poses_out_of_order, 1);
}

static void rail_stuck_accel_b_y(uint32_t *sums)
{
    sums[SENSOR_CHANNEL_ACC_B_Y] = 0u;
}

static void ref_pin_at_zero(uint32_t *sums)
{
    sums[SENSOR_CHANNEL_GYRO_REF_Z] = 0u;
}

static void saturated_gyro_x(uint32_t *sums)
{
    sums[SENSOR_CHANNEL_GYRO_X] = 4u * 4095u;
}

static void test_rail_stuck_channel_faults_then_recovers(void **state)
{
    fixture_t *f = *state;
    app_start(&f->app);
    track(f, 1500);
    /* At the rail it reads saturated at once (gyro-only); after the 50-sample window it is a
     * fault: FAULT state, the estimator keeps going on the gyros, never NaN. */
    bool faulted = false;
    for (int i = 0; i < 60; i++) {
        send_pose(f);
        step_with(f, rail_stuck_accel_b_y);
        assert_true(f->result.output.flags & ESTIMATOR_FLAG_GYRO_ONLY);
        assert_result_finite(&f->result);
        faulted |= f->result.state == APP_STATE_FAULT;
    }
    assert_true(faulted);
    assert_int_equal(f->result.faults, APP_FAULT_SENSOR);
    assert_true(f->result.estimated);
    assert_true(f->result.frontend_status & SENSOR_FRONTEND_ACCEL_FAULT);
    assert_int_equal(f->app.counters.samples_sensor_fault, 11); /* samples 50..60 */
    /* The channel comes back: tracking again once the gate's hold-off has passed. */
    track(f, 100);
    assert_int_equal(f->result.state, APP_STATE_TRACKING);
    assert_false(f->result.output.flags & ESTIMATOR_FLAG_GYRO_ONLY);
}

static void test_ref_pin_at_zero_is_a_fault_at_once(void **state)
{
    fixture_t *f = *state;
    app_start(&f->app);
    track(f, 1500);
    send_pose(f);
    step_with(f, ref_pin_at_zero);
    assert_int_equal(f->result.state, APP_STATE_FAULT);
    assert_true(f->result.frontend_status & SENSOR_FRONTEND_REF_IMPLAUSIBLE);
    assert_true(f->result.output.flags & ESTIMATOR_FLAG_GYRO_SATURATED);
    assert_result_finite(&f->result);
}

static void test_saturated_channel_is_gyro_saturated_not_a_fault(void **state)
{
    fixture_t *f = *state;
    app_start(&f->app);
    track(f, 1500);
    for (int i = 0; i < 10; i++) {
        send_pose(f);
        step_with(f, saturated_gyro_x);
        assert_int_equal(f->result.state, APP_STATE_TRACKING);
        assert_true(f->result.output.flags & ESTIMATOR_FLAG_GYRO_SATURATED);
    }
    assert_result_finite(&f->result);
}

static void test_reconfigure(void **state)
{
    fixture_t *f = *state;
    app_start(&f->app);
    track(f, 1500);
    app_settings_t settings = f->app.settings;
    settings.accel_b_m = settings.accel_a_m; /* d_A = d_B: no gravity from two points */
    assert_int_equal(app_reconfigure(&f->app, &settings), APP_ERROR_SETTINGS);
    track(f, 1);
    assert_int_equal(f->result.state, APP_STATE_TRACKING);

    /* A rate changes nothing the estimator holds: it keeps tracking. */
    settings = f->app.settings;
    settings.posture_rate_hz = 50u;
    assert_int_equal(app_reconfigure(&f->app, &settings), APP_OK);
    f->postures = 0;
    track(f, 1000);
    assert_int_equal(f->result.state, APP_STATE_TRACKING);
    assert_int_equal(f->postures, 50);
    assert_int_equal(f->app.counters.restarts, 0);
    /* A new patient's arm restarts it. */
    settings.upper_arm_m = 0.31f;
    assert_int_equal(app_reconfigure(&f->app, &settings), APP_OK);
    track(f, 1);
    assert_int_equal(f->result.state, APP_STATE_INITIALISING);
    assert_int_equal(f->app.counters.restarts, 1);

    app_reset_filter(&f->app);
    track(f, 1);
    assert_int_equal(f->result.state, APP_STATE_INITIALISING);
    assert_int_equal(f->app.counters.restarts, 2);
}

static void test_counters_saturate(void **state)
{
    fixture_t *f = *state;
    app_start(&f->app);
    track(f, 1);
    f->app.counters.frames_lost = UINT32_MAX - 1u;
    f->sequence += 5;
    track(f, 1);
    assert_int_equal(f->app.counters.frames_lost, UINT32_MAX);
}

static void test_invalid_settings_are_refused(void **state)
{
    (void)state;
    app_settings_t settings;
    app_settings_default(&settings);
    settings.upper_arm_m = NAN;
    app_t *app = malloc(sizeof *app);
    assert_non_null(app);
    assert_int_equal(app_init(app, &settings), APP_ERROR_SETTINGS);
    app_start(app);
    assert_int_equal(app->state, APP_STATE_BOOT);
    free(app);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_boot_until_started, setup, teardown),
        cmocka_unit_test_setup_teardown(test_waits_for_the_robot_pose, setup, teardown),
        cmocka_unit_test_setup_teardown(test_initialises_then_tracks, setup, teardown),
        cmocka_unit_test_setup_teardown(test_stale_pose_then_pose_lost_then_restart, setup,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_lost_and_out_of_order_frames_are_counted, setup,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_absurd_pose_is_rejected_and_counted, setup, teardown),
        cmocka_unit_test_setup_teardown(test_rail_stuck_channel_faults_then_recovers, setup,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_ref_pin_at_zero_is_a_fault_at_once, setup, teardown),
        cmocka_unit_test_setup_teardown(test_saturated_channel_is_gyro_saturated_not_a_fault, setup,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_reconfigure, setup, teardown),
        cmocka_unit_test_setup_teardown(test_counters_saturate, setup, teardown),
        cmocka_unit_test(test_invalid_settings_are_refused),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
