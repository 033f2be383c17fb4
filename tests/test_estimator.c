/* The estimator pipeline through estimator.h: configuration checks, every input rejection
 * path, the status word, the gate, and agreement with the float64 twin on committed golden
 * vectors. Built once per arithmetic (the float build's tree and ARITH=fixed's), with the
 * probe of that build (estimator_probe.h) where a test looks inside; what only the fixed
 * build has (its formats' limits, the lever in Q formats, agreement with the float build
 * side by side) is tests/test_fixed_estimator.c. */
#include "test_support.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "armpose/estimator.h"
#include "estimator_probe.h"
#include "estimator_scenarios.h"
#include "golden_session.h"
#include "resting_arm.h"

#define DEG 0.01745329251994329577f

static void assert_output_finite(const estimator_output_t *out)
{
    const float *values[] = {&out->qs.w,
                             &out->qs.x,
                             &out->qs.y,
                             &out->qs.z,
                             &out->qe.w,
                             &out->qe.x,
                             &out->qe.y,
                             &out->qe.z,
                             &out->qw.w,
                             &out->qw.x,
                             &out->qw.y,
                             &out->qw.z,
                             &out->gyro_bias_radps.x,
                             &out->gyro_bias_radps.y,
                             &out->gyro_bias_radps.z};
    for (size_t i = 0; i < sizeof values / sizeof values[0]; i++) {
        assert_true(isfinite(*values[i]));
    }
    for (int i = 0; i < 7; i++) {
        assert_true(isfinite(out->theta_rad[i]));
    }
}

static uint32_t estimator_step(void *estimator, const estimator_sample_t *sample,
                               estimator_output_t *out)
{
    return estimator_update(estimator, sample, out);
}

static int setup_tracking(void **state)
{
    estimator_t *est = malloc(sizeof *est);
    assert_non_null(est);
    estimator_config_t config;
    estimator_config_default(&config);
    assert_int_equal(estimator_init(est, &config), ESTIMATOR_OK);
    estimator_sample_t sample = resting_sample(resting_theta);
    estimator_output_t out;
    for (int i = 0; i < 1500; i++) {
        estimator_update(est, &sample, &out);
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

static void test_default_config_is_valid(void **state)
{
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    assert_int_equal(estimator_config_validate(&config), ESTIMATOR_OK);
    assert_int_equal(estimator_config_validate(NULL), ESTIMATOR_ERROR_NULL);
    assert_int_equal(estimator_init(NULL, &config), ESTIMATOR_ERROR_NULL);
    estimator_t est;
    assert_int_equal(estimator_init(&est, NULL), ESTIMATOR_ERROR_NULL);
}

typedef void (*config_change_t)(estimator_config_t *c);
static void zero_upper_arm(estimator_config_t *c)
{
    c->upper_arm_m = 0.0f;
}
static void negative_forearm(estimator_config_t *c)
{
    c->forearm_m = -0.27f;
}
static void coincident_accelerometers(estimator_config_t *c)
{
    c->accel_b_m = c->accel_a_m;
}
static void accelerometer_past_elbow(estimator_config_t *c)
{
    c->accel_b_m.z = -0.35f;
}
static void accelerometer_above_shoulder(estimator_config_t *c)
{
    c->accel_a_m.z = 0.01f;
}
static void accelerometer_far_off_axis(estimator_config_t *c)
{
    c->accel_a_m.x = 0.16f;
}
static void bandwidth_beyond_200hz(estimator_config_t *c)
{
    c->angular_accel_bandwidth_hz = 300.0f;
}
static void non_unit_offset(estimator_config_t *c)
{
    c->handle_offset.w = 2.0f;
}
static void nan_length(estimator_config_t *c)
{
    c->accel_a_m.y = NAN;
}
static void infinite_sigma(estimator_config_t *c)
{
    c->gyro_sigma_radps = INFINITY;
}
static void zero_gyro_sigma(estimator_config_t *c)
{
    c->gyro_sigma_radps = 0.0f;
}
static void zero_iterations(estimator_config_t *c)
{
    c->gn_iterations = 0;
}
static void zero_time_constant(estimator_config_t *c)
{
    c->rate_time_constant_s = 0.0f;
}
static void fraction_above_one(estimator_config_t *c)
{
    c->saturation_fraction = 1.5f;
}
static void negative_holdoff(estimator_config_t *c)
{
    c->gate_holdoff_s = -1.0f;
}
static void negative_corner(estimator_config_t *c)
{
    c->accel_filter_hz = -1.0f;
}
static void zero_norm_tolerance(estimator_config_t *c)
{
    c->hand_norm_tolerance = 0.0f;
}
static void zero_gap(estimator_config_t *c)
{
    c->max_gap_s = 0.0f;
}
/* 0x10 m, as a command line once let through: 16 m is no upper arm. */
static void sixteen_metre_upper_arm(estimator_config_t *c)
{
    c->upper_arm_m = 16.0f;
}
static void child_sized_forearm(estimator_config_t *c)
{
    c->forearm_m = 0.05f;
}
static void lunar_gravity(estimator_config_t *c)
{
    c->gravity_mps2 = 1.62f;
}
/* Its inversion's gain 1 / (1 - exp(-2 pi f dt)) is infinite in float. */
static void vanishing_corner(estimator_config_t *c)
{
    c->accel_filter_hz = 1e-30f;
}
static void sub_hertz_corner(estimator_config_t *c)
{
    c->gyro_filter_hz = 0.5f;
}
static void corner_beyond_10khz(estimator_config_t *c)
{
    c->gyro_filter_hz = 2e4f;
}
static void negative_reach_margin(estimator_config_t *c)
{
    c->wrist_reach_margin_m = -0.01f;
}
static void zero_wrist_speed(estimator_config_t *c)
{
    c->max_wrist_speed_mps = 0.0f;
}
static void unreachable_min_wrist(estimator_config_t *c)
{
    c->min_wrist_distance_m = 0.6f;
}
static void gap_below_shortest_sample(estimator_config_t *c)
{
    c->max_gap_s = 5e-5f;
}

static void test_config_errors(void **state)
{
    (void)state;
    const struct {
        config_change_t change;
        estimator_error_t expected;
    } cases[] = {
        {zero_upper_arm, ESTIMATOR_ERROR_GEOMETRY},
        {negative_forearm, ESTIMATOR_ERROR_GEOMETRY},
        {coincident_accelerometers, ESTIMATOR_ERROR_GEOMETRY},
        {accelerometer_past_elbow, ESTIMATOR_ERROR_GEOMETRY},
        {accelerometer_above_shoulder, ESTIMATOR_ERROR_GEOMETRY},
        {accelerometer_far_off_axis, ESTIMATOR_ERROR_GEOMETRY},
        {bandwidth_beyond_200hz, ESTIMATOR_ERROR_LIMITS},
        {non_unit_offset, ESTIMATOR_ERROR_GEOMETRY},
        {nan_length, ESTIMATOR_ERROR_NOT_FINITE},
        {infinite_sigma, ESTIMATOR_ERROR_NOT_FINITE},
        {zero_gyro_sigma, ESTIMATOR_ERROR_TUNING},
        {zero_iterations, ESTIMATOR_ERROR_TUNING},
        {zero_time_constant, ESTIMATOR_ERROR_TUNING},
        {fraction_above_one, ESTIMATOR_ERROR_GATE},
        {negative_holdoff, ESTIMATOR_ERROR_GATE},
        {negative_corner, ESTIMATOR_ERROR_FILTER},
        {zero_norm_tolerance, ESTIMATOR_ERROR_LIMITS},
        {zero_gap, ESTIMATOR_ERROR_LIMITS},
        {sixteen_metre_upper_arm, ESTIMATOR_ERROR_GEOMETRY},
        {child_sized_forearm, ESTIMATOR_ERROR_GEOMETRY},
        {lunar_gravity, ESTIMATOR_ERROR_GEOMETRY},
        {vanishing_corner, ESTIMATOR_ERROR_FILTER},
        {sub_hertz_corner, ESTIMATOR_ERROR_FILTER},
        {corner_beyond_10khz, ESTIMATOR_ERROR_FILTER},
        {negative_reach_margin, ESTIMATOR_ERROR_LIMITS},
        {zero_wrist_speed, ESTIMATOR_ERROR_LIMITS},
        {unreachable_min_wrist, ESTIMATOR_ERROR_LIMITS},
        {gap_below_shortest_sample, ESTIMATOR_ERROR_LIMITS},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        estimator_config_t config;
        estimator_config_default(&config);
        cases[i].change(&config);
        estimator_t est;
        assert_int_equal(estimator_init(&est, &config), cases[i].expected);
        assert_string_not_equal(estimator_error_string(cases[i].expected), "unknown error");
        /* Every refusal names the member and the rule it breaks. */
        estimator_config_fault_t fault;
        assert_int_equal(estimator_validate(&config, &fault), cases[i].expected);
        assert_int_equal(fault.error, cases[i].expected);
        assert_non_null(fault.field);
        assert_non_null(fault.rule);
    }
}

static void test_config_fault_names_the_first_broken_rule(void **state)
{
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    estimator_config_fault_t fault;
    assert_int_equal(estimator_validate(&config, &fault), ESTIMATOR_OK);
    assert_null(fault.field);
    config.upper_arm_m = 16.0f;
    config.gyro_filter_hz = 1e-30f;
    assert_int_equal(estimator_config_check(&config, &fault), ESTIMATOR_ERROR_GEOMETRY);
    assert_string_equal(fault.field, "upper_arm_m");
    assert_string_equal(fault.rule, "must be within [0.1, 0.6] m");
    config.upper_arm_m = 0.6f;
    assert_int_equal(estimator_config_check(&config, &fault), ESTIMATOR_ERROR_FILTER);
    assert_string_equal(fault.field, "gyro_filter_hz");
    config.gyro_filter_hz = 0.0f;
    config.max_rate_radps = NAN;
    assert_int_equal(estimator_config_check(&config, &fault), ESTIMATOR_ERROR_NOT_FINITE);
    assert_string_equal(fault.field, "max_rate_radps");
    assert_int_equal(estimator_config_check(NULL, &fault), ESTIMATOR_ERROR_NULL);
    /* The bounds themselves are accepted. */
    estimator_config_default(&config);
    config.upper_arm_m = 0.6f;
    config.forearm_m = 0.1f;
    config.accel_filter_hz = 1.0f;
    config.gyro_filter_hz = 1e4f;
    assert_int_equal(estimator_config_check(&config, NULL), ESTIMATOR_OK);
}

static void test_converges_at_rest(void **state)
{
    estimator_t *est = *state;
    estimator_sample_t sample = resting_sample(resting_theta);
    estimator_output_t out;
    for (int i = 0; i < 2000; i++) {
        estimator_update(est, &sample, &out);
    }
    assert_output_finite(&out);
    assert_int_equal(out.flags, ESTIMATOR_FLAG_TRACKING);
    /* Noiseless data: the fixed point is the truth, up to float rounding of the fit. */
    for (int i = 0; i < 7; i++) {
        assert_near(out.theta_rad[i], resting_theta[i], 2e-5f);
    }
    /* The bias is observable at rest through the attitude; 3.5 s in it is within 2e-4. */
    assert_vec3_near(out.gyro_bias_radps, resting_bias, 2e-4f);
}

/* A board turned on the arm and a shoulder away from the robot's origin, both set. */
static void test_mounted_board_converges_at_rest(void **state)
{
    (void)state;
    estimator_config_t config;
    resting_mounted_config(&config);
    estimator_t est;
    assert_int_equal(estimator_init(&est, &config), ESTIMATOR_OK);
    scenario_mounted_board_converges(estimator_step, &est);
}

static void test_slipped_board_is_flagged(void **state)
{
    scenario_slipped_board_is_flagged(estimator_step, *state);
}

/* The paper's eq 39 form: the fit's quaternion with one sigma on every component. */
static void test_isotropic_attitude_noise_converges_at_rest(void **state)
{
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    config.attitude_noise_from_fit = false;
    estimator_t est;
    assert_int_equal(estimator_init(&est, &config), ESTIMATOR_OK);
    estimator_sample_t sample = resting_sample(resting_theta);
    estimator_output_t out;
    for (int i = 0; i < 3500; i++) {
        estimator_update(&est, &sample, &out);
    }
    assert_int_equal(out.flags, ESTIMATOR_FLAG_TRACKING);
    for (int i = 0; i < 7; i++) {
        assert_near(out.theta_rad[i], resting_theta[i], 2e-5f);
    }
    assert_vec3_near(out.gyro_bias_radps, resting_bias, 2e-4f);
}

/* Beyond the rejection rules (resting_arm.h), values no Q format of the fixed build holds:
 * both builds refuse them, by their limits or by their formats. */
static void accel_beyond_format(estimator_sample_t *s)
{
    s->accel_a_mps2.x = 1e6f;
}
static void rate_beyond_format(estimator_sample_t *s)
{
    s->gyro_radps.z = -40.0f;
}
static void hand_beyond_format(estimator_sample_t *s)
{
    s->hand.x = 3.0f;
}
static void wrist_beyond_format(estimator_sample_t *s)
{
    s->wrist_m.y = 20.0f;
}

static void assert_rejected_leaves_state_untouched(estimator_t *est, sample_change_t change)
{
    estimator_sample_t good = resting_sample(resting_theta);
    estimator_output_t before, out;
    estimator_update(est, &good, &before);
    estimator_t state_before = *est;
    estimator_sample_t bad = good;
    change(&bad);
    uint32_t flags = estimator_update(est, &bad, &out);
    assert_int_equal(flags, ESTIMATOR_FLAG_TRACKING | ESTIMATOR_FLAG_INPUT_REJECTED);
    assert_int_equal(out.flags, flags);
    /* Everything but the carried time: filter, fit inputs, sensor-filter inversions, gate,
     * the last posture and flags. */
    estimator_t state_after = *est;
    estimator_probe_forget_carried_time(&state_after);
    estimator_probe_forget_carried_time(&state_before);
    assert_memory_equal(&state_after, &state_before, sizeof state_before);
    assert_memory_equal(out.theta_rad, before.theta_rad, sizeof out.theta_rad);
    assert_memory_equal(&out.qs, &before.qs, sizeof out.qs);
    /* The next good sample continues where the last good one left off. */
    flags = estimator_update(est, &good, &out);
    assert_int_equal(flags, ESTIMATOR_FLAG_TRACKING);
    assert_output_finite(&out);
    for (int j = 0; j < 7; j++) {
        assert_near(out.theta_rad[j], resting_theta[j], 1e-4f);
    }
}

static void test_rejected_inputs_leave_state_untouched(void **state)
{
    estimator_t *est = *state;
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
    estimator_t *est = *state;
    estimator_sample_t good = resting_sample(resting_theta);
    /* Out of the limits, and not even a number: both carry their time. */
    estimator_sample_t bad = good, not_a_number = good;
    bad.gyro_radps.z = 20.5f;
    not_a_number.gyro_radps.y = NAN;
    estimator_output_t out;
    for (int i = 0; i < 5; i++) {
        estimator_update(est, i % 2 == 0 ? &bad : &not_a_number, &out);
    }
    /* Float sums 1e-3f five times within 1e-9 s; the fixed build's Q1.30 millisecond,
     * round(2^30 / 1000), is 0.16 ns long, 1 ns over six. */
    assert_true(fabs(estimator_probe_carried_time_s(est) - 5e-3) <= 1e-9);
    estimator_update(est, &good, &out);
    assert_true(estimator_probe_carried_time_s(est) == 0.0);
    assert_true(fabs(estimator_probe_filter_dt_s(est) - 6e-3) <= 1e-9);
}

static void test_rejected_before_start(void **state)
{
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    estimator_t est;
    assert_int_equal(estimator_init(&est, &config), ESTIMATOR_OK);
    estimator_sample_t bad = resting_sample(resting_theta);
    bad.hand.z = NAN;
    estimator_output_t out;
    /* The state is said even before the first fit: initialising. */
    assert_int_equal(estimator_update(&est, &bad, &out),
                     ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_INPUT_REJECTED);
    assert_output_finite(&out);
    assert_false(estimator_started(&est));
    /* Out of reach, and beyond any length format. */
    const float wrist_distances_m[] = {0.7f, 4.5e18f};
    for (size_t i = 0; i < 2; i++) {
        bad = resting_sample(resting_theta);
        bad.wrist_m = vec3_scale(bad.wrist_m, wrist_distances_m[i] / vec3_norm(bad.wrist_m));
        assert_int_equal(estimator_update(&est, &bad, &out),
                         ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_INPUT_REJECTED);
        assert_output_finite(&out);
        assert_false(estimator_started(&est));
    }
}

static void test_wrist_move_is_accepted_once_time_allows_it(void **state)
{
    estimator_t *est = *state;
    scenario_wrist_move_is_accepted_once_time_allows_it(estimator_step, est);
    /* The refused samples' time is the accepted one's. */
    assert_true(fabs(estimator_probe_filter_dt_s(est) - 10e-3) <= 1e-8);
}

/* The last line of defence behind the input checks: a filter state that is not a pose
 * (here forced) restarts from the sample's own fit instead of reaching the output. */
static void test_unusable_filter_state_restarts(void **state)
{
    estimator_t *est = *state;
    estimator_sample_t sample = resting_sample(resting_theta);
    estimator_output_t out;
    if (!estimator_probe_break_attitude(est)) {
        return;
    }
    uint32_t flags = estimator_update(est, &sample, &out);
    assert_int_equal(flags, ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_RESTARTED);
    assert_true(estimator_started(est));
    assert_output_finite(&out);
    assert_near(quat_norm(out.qs), 1.0f, 1e-6f);
    if (!estimator_probe_break_bias(est)) {
        return;
    }
    flags = estimator_update(est, &sample, &out);
    assert_int_equal(flags, ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_RESTARTED);
    for (int i = 0; i < 7; i++) {
        assert_near(out.theta_rad[i], resting_theta[i], 1e-4f);
    }
}

/* Before the first fit dt is not checked: an infinite one between two gated samples must
 * not reach the lever arm's angular acceleration (which it would turn into NaN, and the
 * first fit's gravity with it). */
static void test_unchecked_dt_before_the_first_fit_stays_out_of_the_lever(void **state)
{
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    config.accel_a_m.x = 0.04f;
    config.accel_b_m.x = 0.04f;
    estimator_t est;
    assert_int_equal(estimator_init(&est, &config), ESTIMATOR_OK);
    estimator_sample_t sample = resting_sample(resting_theta);
    sample.sensor_flags = ESTIMATOR_FLAG_ACCEL_SATURATED;
    estimator_output_t out;
    estimator_update(&est, &sample, &out);
    sample.dt_s = INFINITY;
    estimator_update(&est, &sample, &out);
    sample.sensor_flags = 0;
    sample.dt_s = FLT_MAX;
    /* Still in the saturation's hold-off; the next sample starts. */
    assert_int_equal(estimator_update(&est, &sample, &out),
                     ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_GYRO_ONLY);
    assert_int_equal(estimator_update(&est, &sample, &out), ESTIMATOR_FLAG_INITIALISING);
    assert_output_finite(&out);
    for (int i = 0; i < 7; i++) {
        assert_near(out.theta_rad[i], resting_theta[i], 1e-4f);
    }
}

static void test_gap_restarts(void **state)
{
    estimator_t *est = *state;
    estimator_sample_t sample = resting_sample(resting_theta);
    sample.dt_s = 0.5f;
    estimator_output_t out;
    uint32_t flags = estimator_update(est, &sample, &out);
    assert_int_equal(flags, ESTIMATOR_FLAG_RESTARTED | ESTIMATOR_FLAG_INITIALISING);
    assert_output_finite(&out);
    /* Beyond the fixed build's time format (2 s) a gap is clamped, and still restarts. */
    sample.dt_s = 1e4f;
    assert_int_equal(estimator_update(est, &sample, &out),
                     ESTIMATOR_FLAG_RESTARTED | ESTIMATOR_FLAG_INITIALISING);
    /* The restart keeps the wrist it restarted on: the next sample is no jump. */
    sample.dt_s = 1e-3f;
    assert_int_equal(estimator_update(est, &sample, &out), ESTIMATOR_FLAG_INITIALISING);
}

static void test_gyro_only_steps_stay_unit(void **state)
{
    scenario_gyro_only_steps_stay_unit(estimator_step, *state, estimator_probe_unit_tolerance);
}

static void test_saturation_gate_and_holdoff(void **state)
{
    estimator_t *est = *state;
    estimator_sample_t good = resting_sample(resting_theta);
    estimator_sample_t saturated = good;
    saturated.accel_b_mps2.x = 1.7f * 9.81f;
    estimator_output_t out;
    uint32_t flags = estimator_update(est, &saturated, &out);
    assert_int_equal(flags, ESTIMATOR_FLAG_TRACKING | ESTIMATOR_FLAG_GYRO_ONLY |
                                ESTIMATOR_FLAG_ACCEL_SATURATED);
    /* Hold-off 50 ms at 1 kHz. The first good sample still trips the |g| test: the filter
     * inversion differences it against the saturated one. So 1 + 50 samples stay gyro-only,
     * one more where rounding leaves a sliver of hold-off (in float; in Q1.30 seconds, 50
     * steps of round(2^30 / 1000) leave 50 LSB of the 50 ms). */
    int gyro_only = 0;
    for (int i = 0; i < 60; i++) {
        flags = estimator_update(est, &good, &out);
        gyro_only += (flags & ESTIMATOR_FLAG_GYRO_ONLY) != 0;
    }
    assert_in_range(gyro_only, 51, 52);
    assert_int_equal(flags, ESTIMATOR_FLAG_TRACKING);
}

static void test_gate_can_be_disabled(void **state)
{
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    config.gate_enabled = false;
    estimator_t est;
    assert_int_equal(estimator_init(&est, &config), ESTIMATOR_OK);
    estimator_sample_t sample = resting_sample(resting_theta);
    sample.accel_b_mps2.x = 1.7f * 9.81f;
    estimator_output_t out;
    uint32_t flags = 0;
    for (int i = 0; i < 3; i++) {
        flags = estimator_update(&est, &sample, &out);
    }
    assert_int_equal(flags, ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_ACCEL_SATURATED);
}

static void test_first_sample_waits_for_the_gate(void **state)
{
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    estimator_t est;
    assert_int_equal(estimator_init(&est, &config), ESTIMATOR_OK);
    estimator_sample_t sample = resting_sample(resting_theta);
    sample.accel_a_mps2 = vec3_scale(sample.accel_a_mps2, 1.5f); /* |g| far from 9.81 */
    estimator_output_t out;
    assert_int_equal(estimator_update(&est, &sample, &out),
                     ESTIMATOR_FLAG_INITIALISING | ESTIMATOR_FLAG_GYRO_ONLY);
    assert_false(estimator_started(&est));
    assert_output_finite(&out);
}

/* A stale robot pose still drives the elbow and hand joints but not the attitude: the
 * attitude then follows the gyros only, and a wrong pose cannot pull it away. */
static void test_stale_pose_is_gyro_only(void **state)
{
    estimator_t *est = *state;
    estimator_sample_t stale = resting_sample(resting_theta);
    stale.sensor_flags = ESTIMATOR_INPUT_POSE_STALE;
    stale.wrist_m.x += 0.05f; /* the arm moved since: this pose would rotate Q_s by degrees */
    estimator_output_t out;
    quat_t before = estimator_probe_attitude(est);
    uint32_t flags = 0;
    for (int i = 0; i < 100; i++) {
        flags = estimator_update(est, &stale, &out);
    }
    assert_int_equal(flags, ESTIMATOR_FLAG_TRACKING | ESTIMATOR_FLAG_GYRO_ONLY |
                                ESTIMATOR_FLAG_POSE_STALE);
    /* 0.1 s of gyro-only at rest with the bias learnt: the attitude stays within 1e-4 rad. */
    assert_true(quat_angle_between(before, estimator_probe_attitude(est)) < 1e-4f);
    assert_output_finite(&out);
}

static void test_fresh_pose_after_stale_stretch(void **state)
{
    scenario_fresh_pose_after_stale_stretch(estimator_step, *state);
}

static void test_stale_pose_does_not_start(void **state)
{
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    estimator_t est;
    assert_int_equal(estimator_init(&est, &config), ESTIMATOR_OK);
    estimator_sample_t sample = resting_sample(resting_theta);
    sample.sensor_flags = ESTIMATOR_INPUT_POSE_STALE;
    estimator_output_t out;
    assert_int_equal(estimator_update(&est, &sample, &out), ESTIMATOR_FLAG_INITIALISING |
                                                                ESTIMATOR_FLAG_GYRO_ONLY |
                                                                ESTIMATOR_FLAG_POSE_STALE);
    assert_false(estimator_started(&est));
}

static void test_saturated_gyro_axis_is_not_used(void **state)
{
    estimator_t *est = *state;
    estimator_sample_t sample = resting_sample(resting_theta);
    sample.gyro_radps.y = 3.0f; /* beyond 150 deg/s */
    estimator_output_t out;
    vec3_t bias_before = estimator_probe_bias(est);
    uint32_t flags = estimator_update(est, &sample, &out);
    assert_true(flags & ESTIMATOR_FLAG_GYRO_SATURATED);
    assert_false(flags & ESTIMATOR_FLAG_GYRO_ONLY);
    /* A 3 rad/s reading on y through the update would move the y bias by ~1e-3 at least. */
    assert_near(estimator_probe_bias(est).y, bias_before.y, 1e-5f);
}

/* A front end that knows an axis is broken says so; the estimator then ignores whatever the
 * axis reads, even a plausible value (here +0.5 rad/s at rest). */
static void test_gyro_axis_marked_unusable_is_ignored(void **state)
{
    estimator_t *est = *state;
    estimator_sample_t sample = resting_sample(resting_theta);
    sample.gyro_radps.y += 0.5f;
    sample.sensor_flags = ESTIMATOR_INPUT_GYRO_Y_UNUSABLE;
    estimator_output_t out;
    float bias_before = estimator_probe_bias(est).y;
    for (int i = 0; i < 20; i++) {
        assert_int_equal(estimator_update(est, &sample, &out),
                         ESTIMATOR_FLAG_TRACKING | ESTIMATOR_FLAG_GYRO_SATURATED);
        assert_near(estimator_probe_rate(est).y, 0.0f, 1e-3f);
    }
    assert_near(estimator_probe_bias(est).y, bias_before, 1e-6f);
    /* The same reading, not marked, is used: the rate follows it. */
    sample.sensor_flags = 0;
    estimator_update(est, &sample, &out);
    estimator_update(est, &sample, &out);
    assert_true(estimator_probe_rate(est).y > 0.3f);
}

/* A gyro axis that reads the front end's fault value (+150 deg/s) for 10 ms and then comes
 * back: the inverted sample right after the fault is garbage (~ -9 rad/s) and must not reach
 * the filter. Without the one-sample exclusion the attitude jumps by ~1 degree. */
static void test_gyro_axis_recovering_from_a_fault(void **state)
{
    estimator_t *est = *state;
    estimator_sample_t good = resting_sample(resting_theta);
    estimator_sample_t faulted = good;
    faulted.gyro_radps.x = 150.0f * DEG;
    estimator_output_t out;
    float bias_before = estimator_probe_bias(est).x;
    for (int i = 0; i < 10; i++) {
        assert_true(estimator_update(est, &faulted, &out) & ESTIMATOR_FLAG_GYRO_SATURATED);
    }
    float worst_rate = 0.0f, worst_angle = 0.0f;
    for (int i = 0; i < 1000; i++) {
        estimator_update(est, &good, &out);
        worst_rate = fmaxf(worst_rate, fabsf(estimator_probe_rate(est).x));
        for (int j = 0; j < 7; j++) {
            worst_angle = fmaxf(worst_angle, fabsf(out.theta_rad[j] - resting_theta[j]));
        }
    }
    /* At rest the rate stays at the noise-free level; 10 ms without the x gyro cost no more
     * than the attitude updates correct (here < 1e-4 rad), and the bias keeps its value. */
    assert_near(worst_rate, 0.0f, 1e-3f);
    assert_near(worst_angle, 0.0f, 1e-4f);
    assert_near(estimator_probe_bias(est).x, bias_before, 5e-5f);
}

static void test_wrist_out_of_reach_is_clipped(void **state)
{
    estimator_t *est = *state;
    estimator_sample_t sample = resting_sample(resting_theta);
    estimator_output_t out;
    uint32_t flags = 0;
    /* Stretched to 0.6 m, beyond the 0.57 m arm but within the margin, at 5 m/s. */
    float reach = vec3_norm(sample.wrist_m);
    vec3_t direction = vec3_scale(sample.wrist_m, 1.0f / reach);
    for (float r = reach; r < 0.6f;) {
        r = fminf(r + 5e-3f, 0.6f);
        sample.wrist_m = vec3_scale(direction, r);
        flags = estimator_update(est, &sample, &out);
        assert_false(flags & ESTIMATOR_FLAG_INPUT_REJECTED);
    }
    assert_true(flags & ESTIMATOR_FLAG_WRIST_OUT_OF_REACH);
    assert_near(out.theta_rad[3], 1.57079633f, 1e-6f);
    assert_output_finite(&out);
}

static void test_gimbal_postures_are_flagged_and_finite(void **state)
{
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    estimator_t est;
    assert_int_equal(estimator_init(&est, &config), ESTIMATOR_OK);
    const float theta[7] = {20.0f * DEG, 0.0f, 10.0f * DEG, 5.0f * DEG,
                            10.0f * DEG, 0.0f, -10.0f * DEG};
    estimator_sample_t sample = resting_sample(theta);
    estimator_output_t out;
    uint32_t flags = 0;
    for (int i = 0; i < 1200; i++) {
        flags = estimator_update(&est, &sample, &out);
    }
    assert_true(flags & ESTIMATOR_FLAG_GIMBAL_THETA2);
    assert_true(flags & ESTIMATOR_FLAG_GIMBAL_THETA6);
    assert_output_finite(&out);
    /* Only the sums are defined at theta2 = theta6 = 0. */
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
    estimator_t est;
    assert_int_equal(estimator_init(&est, &config), ESTIMATOR_OK);
    estimator_sample_t sample = resting_sample(resting_theta);
    /* The robot reports the handle: Q_R = Q_H * offset^-1. */
    sample.hand = quat_multiply(sample.hand, quat_conjugate(offset));
    estimator_output_t out;
    for (int i = 0; i < 300; i++) {
        estimator_update(&est, &sample, &out);
    }
    for (int i = 4; i < 7; i++) {
        assert_near(out.theta_rad[i], resting_theta[i], 5e-5f);
    }
}

static uint32_t finite_step(void *estimator, const estimator_sample_t *sample,
                            estimator_output_t *out)
{
    uint32_t flags = estimator_update(estimator, sample, out);
    assert_output_finite(out);
    return flags;
}

/* Golden vectors: the CSV files in tests/golden hold a simulated session's inputs and the float64
 * twin's outputs (scripts/armpose/golden.py). */
static void run_golden(const char *name)
{
    estimator_config_t config;
    estimator_config_default(&config);
    estimator_t est;
    assert_int_equal(estimator_init(&est, &config), ESTIMATOR_OK);
    golden_score_t score = golden_replay(name, finite_step, &est);
    /* Bar: either build vs the float64 twin, <= 0.001 deg RMS per joint (1.7e-5 rad), a tenth
     * of the 0.01 deg bar. Float rounding of the fit is ~1e-6 rad per sample and the filter
     * averages it; the fixed build carries 30 bits to float's 24 (it is nearer the twin). */
    if (!(score.worst_joint_rms_rad <= 1.7e-4 * 0.1)) {
        fail_msg("%s worst joint RMS difference %.3g rad", name, score.worst_joint_rms_rad);
    }
    if (!(score.worst_qs_rad <= 1e-4)) {
        fail_msg("%s Q_s max difference %.3g rad", name, score.worst_qs_rad);
    }
    /* The gate decision compares | |g| - 9.81 | to a threshold: on a knife edge the two
     * precisions may differ on a few samples, never more. */
    assert_in_range(score.flag_mismatches, 0, score.rows / 200);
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

/* Last: nothing above, the bad inputs included, made the fixed-point build clamp a result. */
static void test_no_result_was_clamped(void **state)
{
    (void)state;
    assert_int_equal(estimator_probe_clamped_results(), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_default_config_is_valid),
        cmocka_unit_test(test_config_errors),
        cmocka_unit_test(test_config_fault_names_the_first_broken_rule),
        cmocka_unit_test_setup_teardown(test_converges_at_rest, setup_tracking, teardown),
        cmocka_unit_test(test_mounted_board_converges_at_rest),
        cmocka_unit_test_setup_teardown(test_slipped_board_is_flagged, setup_tracking, teardown),
        cmocka_unit_test(test_isotropic_attitude_noise_converges_at_rest),
        cmocka_unit_test_setup_teardown(test_rejected_inputs_leave_state_untouched, setup_tracking,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_rejected_time_is_carried_over, setup_tracking,
                                        teardown),
        cmocka_unit_test(test_rejected_before_start),
        cmocka_unit_test_setup_teardown(test_wrist_move_is_accepted_once_time_allows_it,
                                        setup_tracking, teardown),
        cmocka_unit_test_setup_teardown(test_unusable_filter_state_restarts, setup_tracking,
                                        teardown),
        cmocka_unit_test(test_unchecked_dt_before_the_first_fit_stays_out_of_the_lever),
        cmocka_unit_test_setup_teardown(test_gap_restarts, setup_tracking, teardown),
        cmocka_unit_test_setup_teardown(test_gyro_only_steps_stay_unit, setup_tracking, teardown),
        cmocka_unit_test_setup_teardown(test_saturation_gate_and_holdoff, setup_tracking, teardown),
        cmocka_unit_test(test_gate_can_be_disabled),
        cmocka_unit_test(test_first_sample_waits_for_the_gate),
        cmocka_unit_test_setup_teardown(test_stale_pose_is_gyro_only, setup_tracking, teardown),
        cmocka_unit_test_setup_teardown(test_fresh_pose_after_stale_stretch, setup_tracking,
                                        teardown),
        cmocka_unit_test(test_stale_pose_does_not_start),
        cmocka_unit_test_setup_teardown(test_saturated_gyro_axis_is_not_used, setup_tracking,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_gyro_axis_marked_unusable_is_ignored, setup_tracking,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_gyro_axis_recovering_from_a_fault, setup_tracking,
                                        teardown),
        cmocka_unit_test_setup_teardown(test_wrist_out_of_reach_is_clipped, setup_tracking,
                                        teardown),
        cmocka_unit_test(test_gimbal_postures_are_flagged_and_finite),
        cmocka_unit_test(test_handle_offset),
        cmocka_unit_test(test_golden_fast),
        cmocka_unit_test(test_golden_wall),
        cmocka_unit_test(test_no_result_was_clamped),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
