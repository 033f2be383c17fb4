/* The fixed-point estimator (firmware/fixed/fixed_estimator.h): the float build's tests of
 * estimator.c (configuration, every rejection path, the status word, the gate), its Q-format
 * limits, and agreement on the committed golden vectors with the float64 twin and with the
 * float build run side by side. */
#include "test_support.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "estimator.h"
#include "fixed_estimator.h"
#include "estimator_scenarios.h"
#include "golden_session.h"
#include "resting_arm.h"
#include "two_point_gravity.h"

#define DEG 0.01745329251994329577f
#define Q26 67108864.0

static uint32_t step(fx_estimator_t *est, const estimator_sample_t *sample, estimator_output_t *out)
{
    fx_estimator_sample_t fixed;
    fx_estimator_output_t fixed_out;
    fx_estimator_sample_from_float(sample, &fixed);
    uint32_t flags = fx_estimator_update(est, &fixed, &fixed_out);
    fx_estimator_output_to_float(&fixed_out, out);
    assert_int_equal(out->flags, flags);
    return flags;
}

static uint32_t fixed_step(void *estimator, const estimator_sample_t *sample,
                           estimator_output_t *out)
{
    return step(estimator, sample, out);
}

static uint32_t float_step(void *estimator, const estimator_sample_t *sample,
                           estimator_output_t *out)
{
    return estimator_update(estimator, sample, out);
}

static double theta_of(const fx_estimator_t *est, int i)
{
    return (double)est->posture.theta[i] / Q26;
}

static int setup_tracking(void **state)
{
    fx_estimator_t *est = malloc(sizeof *est);
    assert_non_null(est);
    estimator_config_t config;
    estimator_config_default(&config);
    assert_int_equal(fx_estimator_init(est, &config), ESTIMATOR_OK);
    estimator_sample_t sample = resting_sample(resting_theta);
    estimator_output_t out;
    for (int i = 0; i < 1500; i++) {
        step(est, &sample, &out);
    }
    assert_true(out.flags & ESTIMATOR_FLAG_TRACKING);
    *state = est;
    return 0;
}

static int teardown(void **state)
{
    free(*state);
    return 0;
}

/* ---------------------------------------------------------------------------------------
 * Configuration */

static void test_default_config_is_accepted(void **state)
{
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    fx_estimator_t est;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    assert_int_equal(fx_estimator_init(NULL, &config), ESTIMATOR_ERROR_NULL);
    assert_int_equal(fx_estimator_init(&est, NULL), ESTIMATOR_ERROR_NULL);
}

typedef void (*config_change_t)(estimator_config_t *c);
/* The float build's own checks come first. */
static void zero_upper_arm(estimator_config_t *c) { c->upper_arm_m = 0.0f; }
static void nan_length(estimator_config_t *c) { c->accel_a_m.z = NAN; }
/* Off the axis the lever is compensated here too (below), up to the common 0.15 m. */
static void far_off_axis_accelerometer(estimator_config_t *c) { c->accel_b_m.y = 0.16f; }
/* Then the Q formats' limits. */
static void long_upper_arm(estimator_config_t *c) { c->upper_arm_m = 5.0f; }
static void close_accelerometers(estimator_config_t *c) { c->accel_b_m.z = c->accel_a_m.z - 0.005f; }
static void long_holdoff(estimator_config_t *c) { c->gate_holdoff_s = 2.5f; }
static void long_gap(estimator_config_t *c) { c->max_gap_s = 3.0f; }
static void accel_limit_beyond_format(estimator_config_t *c) { c->max_accel_mps2 = 300.0f; }
static void rate_limit_beyond_format(estimator_config_t *c) { c->max_rate_radps = 40.0f; }
static void vanishing_corner(estimator_config_t *c) { c->accel_filter_hz = 1e-30f; }

static void test_config_errors(void **state)
{
    (void)state;
    const struct {
        config_change_t change;
        estimator_error_t expected;
    } cases[] = {
        {zero_upper_arm, ESTIMATOR_ERROR_GEOMETRY},
        {nan_length, ESTIMATOR_ERROR_NOT_FINITE},
        {far_off_axis_accelerometer, ESTIMATOR_ERROR_GEOMETRY},
        {long_upper_arm, ESTIMATOR_ERROR_GEOMETRY},
        {close_accelerometers, ESTIMATOR_ERROR_GEOMETRY},
        {long_holdoff, ESTIMATOR_ERROR_GATE},
        {long_gap, ESTIMATOR_ERROR_LIMITS},
        {accel_limit_beyond_format, ESTIMATOR_ERROR_LIMITS},
        {rate_limit_beyond_format, ESTIMATOR_ERROR_LIMITS},
        {vanishing_corner, ESTIMATOR_ERROR_FILTER},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        estimator_config_t config;
        estimator_config_default(&config);
        cases[i].change(&config);
        fx_estimator_t est;
        assert_int_equal(fx_estimator_init(&est, &config), cases[i].expected);
        estimator_config_fault_t fault;
        assert_int_equal(fx_estimator_config_check(&config, &fault), cases[i].expected);
        assert_non_null(fault.field);
        assert_non_null(fault.rule);
    }
    /* The formats' own rules are named as such. */
    estimator_config_t config;
    estimator_config_default(&config);
    long_holdoff(&config);
    estimator_config_fault_t fault;
    assert_int_equal(estimator_config_check(&config, &fault), ESTIMATOR_OK);
    assert_int_equal(fx_estimator_config_check(&config, &fault), ESTIMATOR_ERROR_GATE);
    assert_string_equal(fault.field, "gate_holdoff_s");
    assert_string_equal(fault.rule, "must be below 2 s (fixed point)");
}

/* ---------------------------------------------------------------------------------------
 * Behaviour, as test_estimator.c checks it for the float build */

static void test_converges_at_rest(void **state)
{
    fx_estimator_t *est = *state;
    estimator_sample_t sample = resting_sample(resting_theta);
    estimator_output_t out;
    for (int i = 0; i < 2000; i++) {
        step(est, &sample, &out);
    }
    assert_int_equal(out.flags, ESTIMATOR_FLAG_TRACKING);
    /* Noiseless data: the fixed point of the filter is the truth up to the rounding of the
     * float inputs (~3e-8 relative) and of the fit; the float build meets 2e-5 as well. */
    for (int i = 0; i < 7; i++) {
        assert_near(out.theta_rad[i], resting_theta[i], 2e-5f);
    }
    assert_vec3_near(out.gyro_bias_radps, resting_bias, 2e-4f);
}

/* A board turned on the arm and a shoulder away from the robot's origin, both set. */
static void test_mounted_board_converges_at_rest(void **state)
{
    (void)state;
    estimator_config_t config;
    resting_mounted_config(&config);
    fx_estimator_t est;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    scenario_mounted_board_converges(fixed_step, &est);
}

static void test_slipped_board_is_flagged(void **state)
{
    scenario_slipped_board_is_flagged(fixed_step, *state);
}

static void test_isotropic_attitude_noise_converges_at_rest(void **state)
{
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    config.attitude_noise_from_fit = false;
    fx_estimator_t est;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    estimator_sample_t sample = resting_sample(resting_theta);
    estimator_output_t out;
    for (int i = 0; i < 3500; i++) {
        step(&est, &sample, &out);
    }
    assert_int_equal(out.flags, ESTIMATOR_FLAG_TRACKING);
    for (int i = 0; i < 7; i++) {
        assert_near(out.theta_rad[i], resting_theta[i], 2e-5f);
    }
    assert_vec3_near(out.gyro_bias_radps, resting_bias, 2e-4f);
}

/* Beyond the rejection rules of both builds (resting_arm.h): values the Q formats cannot
 * hold. */
static void accel_beyond_format(estimator_sample_t *s) { s->accel_a_mps2.x = 1e6f; }
static void rate_beyond_format(estimator_sample_t *s) { s->gyro_radps.z = -40.0f; }
static void hand_beyond_format(estimator_sample_t *s) { s->hand.x = 3.0f; }
static void wrist_beyond_format(estimator_sample_t *s) { s->wrist_m.y = 20.0f; }

static void assert_rejected_leaves_state_untouched(fx_estimator_t *est, sample_change_t change)
{
    estimator_sample_t good = resting_sample(resting_theta);
    estimator_output_t before, out;
    step(est, &good, &before);
    fx_estimator_t state_before = *est;
    estimator_sample_t bad = good;
    change(&bad);
    uint32_t flags = step(est, &bad, &out);
    assert_int_equal(flags, ESTIMATOR_FLAG_TRACKING | ESTIMATOR_FLAG_INPUT_REJECTED);
    /* Everything but the carried time: filter, fit inputs, sensor-filter inversions, gate,
     * the last posture and flags. */
    fx_estimator_t state_after = *est;
    state_after.pending_dt = state_before.pending_dt;
    assert_memory_equal(&state_after, &state_before, sizeof state_before);
    assert_memory_equal(out.theta_rad, before.theta_rad, sizeof out.theta_rad);
    flags = step(est, &good, &out);
    assert_int_equal(flags, ESTIMATOR_FLAG_TRACKING);
    for (int j = 0; j < 7; j++) {
        assert_near(out.theta_rad[j], resting_theta[j], 1e-4f);
    }
}

static void test_rejected_inputs_leave_state_untouched(void **state)
{
    fx_estimator_t *est = *state;
    const sample_change_t beyond_formats[] = {accel_beyond_format, rate_beyond_format,
                                              hand_beyond_format, wrist_beyond_format};
    for (size_t i = 0; i < REJECTED_SAMPLE_CHANGES; i++) {
        assert_rejected_leaves_state_untouched(est, rejected_sample_changes[i]);
    }
    for (size_t i = 0; i < sizeof beyond_formats / sizeof beyond_formats[0]; i++) {
        assert_rejected_leaves_state_untouched(est, beyond_formats[i]);
    }
}

static void test_rejected_time_is_carried_over(void **state)
{
    fx_estimator_t *est = *state;
    estimator_sample_t good = resting_sample(resting_theta);
    /* Out of the limits, and not even representable: both carry their time. */
    estimator_sample_t bad = good, unrepresentable = good;
    bad.gyro_radps.z = 20.5f;
    unrepresentable.gyro_radps.y = NAN;
    estimator_output_t out;
    for (int i = 0; i < 5; i++) {
        step(est, i % 2 == 0 ? &bad : &unrepresentable, &out);
    }
    const int32_t one_ms = 1073742; /* round(1e-3f * 2^30) */
    assert_int_equal(est->pending_dt, 5 * one_ms);
    step(est, &good, &out);
    assert_int_equal(est->pending_dt, 0);
    assert_int_equal(est->ekf.cached_dt, 6 * one_ms);
}

static void test_rejected_before_start(void **state)
{
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    fx_estimator_t est;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    estimator_sample_t bad = resting_sample(resting_theta);
    bad.hand.z = NAN;
    estimator_output_t out;
    assert_int_equal(step(&est, &bad, &out),
                     ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_INPUT_REJECTED);
    assert_false(est.started);
    bad = resting_sample(resting_theta);
    bad.wrist_m = vec3_scale(bad.wrist_m, 0.7f / vec3_norm(bad.wrist_m));
    assert_int_equal(step(&est, &bad, &out),
                     ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_INPUT_REJECTED);
    assert_false(est.started);
}

static void test_wrist_move_is_accepted_once_time_allows_it(void **state)
{
    fx_estimator_t *est = *state;
    scenario_wrist_move_is_accepted_once_time_allows_it(fixed_step, est);
    assert_int_equal(est->ekf.cached_dt, 10 * 1073742); /* round(1e-3f * 2^30) each */
}

static void test_gap_restarts(void **state)
{
    fx_estimator_t *est = *state;
    estimator_sample_t sample = resting_sample(resting_theta);
    estimator_output_t out;
    sample.dt_s = 0.5f;
    assert_int_equal(step(est, &sample, &out),
                     ESTIMATOR_FLAG_RESTARTED | ESTIMATOR_FLAG_INITIALISING);
    /* Beyond the time format (2 s) a gap is clamped, and still restarts. */
    sample.dt_s = 1e4f;
    assert_int_equal(step(est, &sample, &out),
                     ESTIMATOR_FLAG_RESTARTED | ESTIMATOR_FLAG_INITIALISING);
    sample.dt_s = 1e-3f;
    assert_int_equal(step(est, &sample, &out), ESTIMATOR_FLAG_INITIALISING);
}

static void test_gyro_only_steps_stay_unit(void **state)
{
    scenario_gyro_only_steps_stay_unit(fixed_step, *state, 2e-6f);
}

static void test_saturation_gate_and_holdoff(void **state)
{
    fx_estimator_t *est = *state;
    estimator_sample_t good = resting_sample(resting_theta);
    estimator_sample_t saturated = good;
    saturated.accel_b_mps2.x = 1.7f * 9.81f;
    estimator_output_t out;
    uint32_t flags = step(est, &saturated, &out);
    assert_int_equal(flags, ESTIMATOR_FLAG_TRACKING | ESTIMATOR_FLAG_GYRO_ONLY |
                                ESTIMATOR_FLAG_ACCEL_SATURATED);
    /* As in the float build: the first good sample trips the |g| test through the filter
     * inversion, then 50 ms of hold-off; in Q1.30 seconds 50 steps of round(2^30 / 1000)
     * leave 50 LSB of the 50 ms, one sample more. */
    int gyro_only = 0;
    for (int i = 0; i < 60; i++) {
        flags = step(est, &good, &out);
        gyro_only += (flags & ESTIMATOR_FLAG_GYRO_ONLY) != 0;
    }
    assert_in_range(gyro_only, 51, 52);
    assert_int_equal(flags, ESTIMATOR_FLAG_TRACKING);
}

static void test_first_sample_waits_for_the_gate(void **state)
{
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    fx_estimator_t est;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    estimator_sample_t sample = resting_sample(resting_theta);
    sample.accel_a_mps2 = vec3_scale(sample.accel_a_mps2, 1.5f);
    estimator_output_t out;
    assert_int_equal(step(&est, &sample, &out),
                     ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_GYRO_ONLY);
    assert_false(est.started);
}

static void test_stale_pose_is_gyro_only(void **state)
{
    fx_estimator_t *est = *state;
    estimator_sample_t stale = resting_sample(resting_theta);
    stale.sensor_flags = ESTIMATOR_INPUT_POSE_STALE;
    stale.wrist_m.x += 0.05f;
    estimator_output_t out;
    double before = theta_of(est, 0);
    uint32_t flags = 0;
    for (int i = 0; i < 100; i++) {
        flags = step(est, &stale, &out);
    }
    assert_int_equal(flags, ESTIMATOR_FLAG_TRACKING | ESTIMATOR_FLAG_GYRO_ONLY |
                                ESTIMATOR_FLAG_POSE_STALE);
    assert_true(fabs(theta_of(est, 0) - before) < 1e-4);
}

static void test_fresh_pose_after_stale_stretch(void **state)
{
    scenario_fresh_pose_after_stale_stretch(fixed_step, *state);
}

static void test_saturated_gyro_axis_is_not_used(void **state)
{
    fx_estimator_t *est = *state;
    estimator_sample_t sample = resting_sample(resting_theta);
    sample.gyro_radps.y = 3.0f;
    estimator_output_t out;
    int32_t bias_before = est->ekf.bias[1];
    uint32_t flags = step(est, &sample, &out);
    assert_true(flags & ESTIMATOR_FLAG_GYRO_SATURATED);
    assert_false(flags & ESTIMATOR_FLAG_GYRO_ONLY);
    assert_true(fabs((double)(est->ekf.bias[1] - bias_before) / Q26) < 1e-5);
}

static void test_wrist_out_of_reach_is_clipped(void **state)
{
    fx_estimator_t *est = *state;
    estimator_sample_t sample = resting_sample(resting_theta);
    estimator_output_t out;
    uint32_t flags = 0;
    float reach = vec3_norm(sample.wrist_m);
    vec3_t direction = vec3_scale(sample.wrist_m, 1.0f / reach);
    for (float r = reach; r < 0.6f;) {
        r = fminf(r + 5e-3f, 0.6f);
        sample.wrist_m = vec3_scale(direction, r);
        flags = step(est, &sample, &out);
        assert_false(flags & ESTIMATOR_FLAG_INPUT_REJECTED);
    }
    assert_true(flags & ESTIMATOR_FLAG_WRIST_OUT_OF_REACH);
    assert_near(out.theta_rad[3], 1.57079633f, 1e-6f);
}

static void test_gimbal_postures_are_flagged(void **state)
{
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    fx_estimator_t est;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    const float theta[7] = {20.0f * DEG, 0.0f, 10.0f * DEG, 5.0f * DEG,
                            10.0f * DEG, 0.0f, -10.0f * DEG};
    estimator_sample_t sample = resting_sample(theta);
    estimator_output_t out;
    uint32_t flags = 0;
    for (int i = 0; i < 1200; i++) {
        flags = step(&est, &sample, &out);
    }
    assert_true(flags & ESTIMATOR_FLAG_GIMBAL_THETA2);
    assert_true(flags & ESTIMATOR_FLAG_GIMBAL_THETA6);
    assert_near(out.theta_rad[0] + out.theta_rad[2], theta[0] + theta[2], 1e-3f);
    assert_near(out.theta_rad[4] + out.theta_rad[6], theta[4] + theta[6], 1e-3f);
}

static void test_handle_offset(void **state)
{
    (void)state;
    const quat_t offset = quat_normalise((quat_t){0.9f, 0.1f, -0.3f, 0.2f});
    estimator_config_t config;
    estimator_config_default(&config);
    config.handle_offset = offset;
    fx_estimator_t est;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    estimator_sample_t sample = resting_sample(resting_theta);
    sample.hand = quat_multiply(sample.hand, quat_conjugate(offset));
    estimator_output_t out;
    for (int i = 0; i < 300; i++) {
        step(&est, &sample, &out);
    }
    for (int i = 4; i < 7; i++) {
        assert_near(out.theta_rad[i], resting_theta[i], 5e-5f);
    }
}

/* ---------------------------------------------------------------------------------------
 * Points off the humeral axis: the lever-arm compensation (fixed_lever.h) */

static double q27(int32_t raw)
{
    return fx_to_double(raw, FX_LENGTH_FRAC);
}

static void assert_close(double value, double expected, double tolerance)
{
    if (!(fabs(value - expected) <= tolerance)) {
        fail_msg("%.9g is not within %.3g of %.9g", value, tolerance, expected);
    }
}

/* Anywhere within the common rules' 0.15 m: the lever is the float build's p_r, in the
 * board's axes; on the axis there is none. */
static void test_off_axis_points_are_accepted(void **state)
{
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    fx_estimator_t est;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    assert_false(est.lever.active);
    config.accel_a_m = (vec3_t){0.15f, 0.0f, -0.10f};
    config.accel_b_m = (vec3_t){0.0f, -0.15f, -0.22f};
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    two_point_gravity_t gravity;
    assert_true(two_point_gravity_init(&gravity, config.accel_a_m, config.accel_b_m));
    assert_true(est.lever.active);
    /* w_A = 0.22 / 0.12, w_B = -0.10 / 0.12: p_r = (0.275, 0.125, 0) m. */
    assert_close(q27(est.lever.lever.x), 0.275, 1e-7);
    assert_close(q27(est.lever.lever.y), 0.125, 1e-7);
    assert_int_equal(est.lever.lever.z, 0);
    assert_close(q27(est.lever.lever.x), (double)gravity.lever_m.x, 1e-7);
    /* Turned on the arm: R(mount)^T p_r, as the float build's lever_board_m. */
    config.mount = resting_mount;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    vec3_t board = quat_rotate_inverse(quat_normalise(resting_mount), gravity.lever_m);
    assert_close(q27(est.lever.lever.x), (double)board.x, 1e-7);
    assert_close(q27(est.lever.lever.y), (double)board.y, 1e-7);
    assert_close(q27(est.lever.lever.z), (double)board.z, 1e-7);
}

/* The largest lever a configuration can have: weights near the format's 16, the points on
 * opposite sides, 4.4 m. Through the swing (its readings, the points' own) the fit's
 * gravity is far off and the gate holds; nothing clamps and the output stays a posture. */
static void test_largest_lever_runs_without_clamping(void **state)
{
    (void)state;
    estimator_config_t config;
    scenario_off_axis_config(&config);
    config.accel_a_m = (vec3_t){0.15f, 0.0f, -0.100f};
    config.accel_b_m = (vec3_t){-0.15f, 0.0f, -0.107f};
    fx_estimator_t est;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    assert_true(q27(est.lever.lever.x) > 4.4);
    estimator_output_t out;
    for (int k = 0; k < 1000; k++) {
        estimator_sample_t sample = scenario_off_axis_swing_sample(k, QUAT_IDENTITY, NULL);
        step(&est, &sample, &out);
        assert_near(quat_norm(out.qs), 1.0f, 1e-6f);
    }
}

/* The float build's rule: an infinite dt before the first fit (here the format's clamp of
 * a huge one; an infinite one does not convert and is refused) starts the motion again. */
static void test_unchecked_dt_before_the_first_fit_stays_out_of_the_lever(void **state)
{
    (void)state;
    estimator_config_t config;
    scenario_off_axis_config(&config);
    fx_estimator_t est;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    estimator_sample_t sample = resting_sample(resting_theta);
    sample.sensor_flags = ESTIMATOR_FLAG_ACCEL_SATURATED;
    estimator_output_t out;
    step(&est, &sample, &out);
    sample.sensor_flags = 0;
    sample.dt_s = FLT_MAX;
    assert_int_equal(step(&est, &sample, &out),
                     ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_GYRO_ONLY);
    assert_int_equal(step(&est, &sample, &out), ESTIMATOR_FLAG_INITIALISING);
    assert_int_equal(est.angular_acceleration.acceleration.x, 0);
    for (int i = 0; i < 7; i++) {
        assert_near(out.theta_rad[i], resting_theta[i], 1e-4f);
    }
}

/* On the axis nothing of the compensation runs (the on-axis results are those of the code
 * before it, bit for bit). */
static void test_on_axis_points_leave_the_observer_alone(void **state)
{
    fx_estimator_t *est = *state;
    assert_false(est->lever.active);
    assert_false(est->angular_acceleration.primed);
}

/* The 1 Hz swing of estimator_scenarios.h with the points 4.6 cm off the axis: measured worst
 * joint error 1.2e-3 rad, bare or mounted (the same swing read by points on the axis, told
 * so: 1.26e-3, the filter's own lag in so brisk a swing); bound 1.5x. */
#define SWING_BOUND_RAD 1.8e-3

static void test_off_axis_swing_is_tracked(void **state)
{
    (void)state;
    estimator_config_t config;
    scenario_off_axis_config(&config);
    fx_estimator_t est;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    scenario_off_axis_swing_is_tracked(fixed_step, &est, QUAT_IDENTITY, SWING_BOUND_RAD);
}

static void test_off_axis_mounted_swing_is_tracked(void **state)
{
    (void)state;
    estimator_config_t config;
    scenario_off_axis_config(&config);
    config.mount = resting_mount;
    fx_estimator_t est;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    scenario_off_axis_swing_is_tracked(fixed_step, &est, resting_mount, SWING_BOUND_RAD);
}

/* The same swing told the points as if on the axis: what the compensation removes (measured
 * 4.3e-2 rad against 1.2e-3; asserted 10x). */
static void test_uncompensated_lever_costs_what_the_compensation_removes(void **state)
{
    (void)state;
    estimator_config_t config;
    scenario_off_axis_config(&config);
    fx_estimator_t est;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    double told = scenario_off_axis_swing_worst_error(fixed_step, &est, QUAT_IDENTITY);
    config.accel_a_m.x = config.accel_a_m.y = 0.0f;
    config.accel_b_m.x = config.accel_b_m.y = 0.0f;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    double untold = scenario_off_axis_swing_worst_error(fixed_step, &est, QUAT_IDENTITY);
    printf("off-axis swing: worst joint error %.3g rad compensated, %.3g rad told on the axis\n",
           told, untold);
    assert_true(untold > 10.0 * told);
}

/* Both builds side by side on the swing, mounted, after its first second: measured worst
 * joint RMS 3.2e-5 rad, max 6.6e-5 (points on the axis, the same swing: 1.9e-5, 6.2e-5),
 * float's own error in a swing this fast (the compensation in fixed point is within 5 LSB of
 * double, float's within 1,000: test_fixed_lever.c). Bounds 1.5x; the flags may differ on
 * the sample where settling ends (one here), as on the golden vectors. */
static void test_off_axis_swing_follows_the_float_build(void **state)
{
    (void)state;
    estimator_config_t config;
    scenario_off_axis_config(&config);
    config.mount = resting_mount;
    fx_estimator_t fixed;
    estimator_t reference;
    assert_int_equal(fx_estimator_init(&fixed, &config), ESTIMATOR_OK);
    assert_int_equal(estimator_init(&reference, &config), ESTIMATOR_OK);
    double sum_sq[7] = {0}, worst = 0.0;
    int rows = 0, flag_mismatch = 0;
    for (int k = 0; k <= 4000; k++) {
        estimator_sample_t sample = scenario_off_axis_swing_sample(k, resting_mount, NULL);
        estimator_output_t out, float_out;
        uint32_t flags = step(&fixed, &sample, &out);
        flag_mismatch += flags != float_step(&reference, &sample, &float_out);
        if (k < 1000) {
            continue;
        }
        for (int i = 0; i < 7; i++) {
            double d = (double)out.theta_rad[i] - (double)float_out.theta_rad[i];
            sum_sq[i] += d * d;
            worst = fmax(worst, fabs(d));
        }
        rows++;
    }
    double worst_rms = 0.0;
    for (int i = 0; i < 7; i++) {
        worst_rms = fmax(worst_rms, sqrt(sum_sq[i] / rows));
    }
    printf("off-axis swing: fixed vs float worst joint RMS %.3g rad, max %.3g rad; flag "
           "mismatches %d\n", worst_rms, worst, flag_mismatch);
    assert_true(worst_rms <= 5e-5);
    assert_true(worst <= 1e-4);
    assert_in_range(flag_mismatch, 0, 4);
}

/* ---------------------------------------------------------------------------------------
 * Golden vectors: the fixed build against the float64 twin, and against the float build on
 * the same rows */

static void run_golden(const char *name)
{
    FILE *f = golden_open(name);
    estimator_config_t config;
    estimator_config_default(&config);
    fx_estimator_t fixed;
    estimator_t reference;
    assert_int_equal(fx_estimator_init(&fixed, &config), ESTIMATOR_OK);
    assert_int_equal(estimator_init(&reference, &config), ESTIMATOR_OK);
    double twin_sq[7] = {0}, float_sq[7] = {0};
    double worst_qs_twin = 0.0, worst_joint_float = 0.0;
    int rows = 0, flag_mismatch = 0;
    double previous_t = 0.0;
    golden_row_t row;
    while (golden_read_row(f, &row)) {
        row.sample.dt_s = rows == 0 ? 0.0f : (float)(row.t - previous_t);
        previous_t = row.t;
        estimator_output_t out, float_out;
        uint32_t flags = step(&fixed, &row.sample, &out);
        estimator_update(&reference, &row.sample, &float_out);
        flag_mismatch += flags != row.flags;
        for (int i = 0; i < 7; i++) {
            double d = (double)out.theta_rad[i] - (double)row.theta[i];
            twin_sq[i] += d * d;
            double e = (double)out.theta_rad[i] - (double)float_out.theta_rad[i];
            float_sq[i] += e * e;
            worst_joint_float = fmax(worst_joint_float, fabs(e));
        }
        worst_qs_twin = fmax(worst_qs_twin, (double)quat_angle_between(out.qs, row.qs));
        rows++;
    }
    fclose(f);
    assert_true(rows > 1000);
    double worst_twin = 0.0, worst_float = 0.0;
    for (int i = 0; i < 7; i++) {
        worst_twin = fmax(worst_twin, sqrt(twin_sq[i] / rows));
        worst_float = fmax(worst_float, sqrt(float_sq[i] / rows));
    }
    printf("%s: fixed vs twin worst joint RMS %.3g rad, Q_s max %.3g rad; fixed vs float "
           "worst joint RMS %.3g rad, max %.3g rad; flag mismatches %d of %d\n",
           name, worst_twin, worst_qs_twin, worst_float, worst_joint_float, flag_mismatch, rows);
    /* Measured 3.8e-7 (fast) and 1.5e-6 rad (wall) against the twin, Q_s max 1.1e-6 and
     * 8.8e-6: nearer the twin than the float build (4.0e-6, 1.3e-5), since the quaternion,
     * covariance and fit carry 30 bits to float's 24. The bounds are 1.5x the worse of
     * the two sessions. Against the float build the difference is the float build's own
     * error (3.9e-6, 1.3e-5 rad RMS): bounded at 2e-5 rad, 0.0011 deg, where the bar
     * allows 0.05 deg. */
    if (!(worst_twin <= 2.5e-6)) {
        fail_msg("%s: fixed vs twin worst joint RMS %.3g rad", name, worst_twin);
    }
    if (!(worst_qs_twin <= 1.5e-5)) {
        fail_msg("%s: fixed vs twin Q_s max %.3g rad", name, worst_qs_twin);
    }
    if (!(worst_float <= 2e-5)) {
        fail_msg("%s: fixed vs float worst joint RMS %.3g rad", name, worst_float);
    }
    /* The gate's | |g| - 9.81 | threshold decides a few knife-edge samples differently. */
    assert_in_range(flag_mismatch, 0, rows / 200);
}

static void test_golden_fast(void **state)
{
    (void)state;
    run_golden("fast.csv");
}

static void test_golden_wall(void **state)
{
    (void)state;
    run_golden("wall.csv");
}

/* Last: nothing above, the bad inputs included, made the fixed-point layer clamp a result
 * (the sanitized build counts every clamp, fixed_point.h). */
static void test_no_result_was_clamped(void **state)
{
    (void)state;
#ifdef FX_COUNT_SATURATIONS
    assert_int_equal(fx_saturations, 0);
#else
    fail_msg("built without FX_COUNT_SATURATIONS: the Makefile's sanitized builds define it");
#endif
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_default_config_is_accepted),
        cmocka_unit_test(test_config_errors),
        cmocka_unit_test_setup_teardown(test_converges_at_rest, setup_tracking, teardown),
        cmocka_unit_test(test_mounted_board_converges_at_rest),
        cmocka_unit_test_setup_teardown(test_slipped_board_is_flagged, setup_tracking, teardown),
        cmocka_unit_test(test_isotropic_attitude_noise_converges_at_rest),
        cmocka_unit_test_setup_teardown(test_rejected_inputs_leave_state_untouched,
                                        setup_tracking, teardown),
        cmocka_unit_test_setup_teardown(test_rejected_time_is_carried_over, setup_tracking,
                                        teardown),
        cmocka_unit_test(test_rejected_before_start),
        cmocka_unit_test_setup_teardown(test_wrist_move_is_accepted_once_time_allows_it,
                                        setup_tracking, teardown),
        cmocka_unit_test_setup_teardown(test_gap_restarts, setup_tracking, teardown),
        cmocka_unit_test_setup_teardown(test_gyro_only_steps_stay_unit, setup_tracking,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_saturation_gate_and_holdoff, setup_tracking,
                                        teardown),
        cmocka_unit_test(test_first_sample_waits_for_the_gate),
        cmocka_unit_test_setup_teardown(test_stale_pose_is_gyro_only, setup_tracking, teardown),
        cmocka_unit_test_setup_teardown(test_fresh_pose_after_stale_stretch, setup_tracking,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_saturated_gyro_axis_is_not_used, setup_tracking,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_wrist_out_of_reach_is_clipped, setup_tracking,
                                        teardown),
        cmocka_unit_test(test_gimbal_postures_are_flagged),
        cmocka_unit_test(test_handle_offset),
        cmocka_unit_test(test_off_axis_points_are_accepted),
        cmocka_unit_test(test_largest_lever_runs_without_clamping),
        cmocka_unit_test(test_unchecked_dt_before_the_first_fit_stays_out_of_the_lever),
        cmocka_unit_test_setup_teardown(test_on_axis_points_leave_the_observer_alone,
                                        setup_tracking, teardown),
        cmocka_unit_test(test_off_axis_swing_is_tracked),
        cmocka_unit_test(test_off_axis_mounted_swing_is_tracked),
        cmocka_unit_test(test_uncompensated_lever_costs_what_the_compensation_removes),
        cmocka_unit_test(test_off_axis_swing_follows_the_float_build),
        cmocka_unit_test(test_golden_fast),
        cmocka_unit_test(test_golden_wall),
        cmocka_unit_test(test_no_result_was_clamped),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
