/* What only the fixed-point estimator (armpose/fixed/fixed_estimator.h) has: its Q formats'
 * limits, the lever-arm compensation in Q formats, and agreement with the float build run
 * side by side (on the swing and on the golden vectors). The behaviour both builds promise
 * is tests/test_estimator.c, which make test builds and runs for each. */
#include "test_support.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "armpose/estimator.h"
#include "armpose/fixed/fixed_estimator.h"
#include "estimator_scenarios.h"
#include "golden_session.h"
#include "resting_arm.h"
#include "armpose/two_point_gravity.h"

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

/* ---------------------------------------------------------------------------------------
 * Configuration: the Q formats' limits, checked after the common rules */

typedef void (*config_change_t)(estimator_config_t *c);
static void long_upper_arm(estimator_config_t *c)
{
    c->upper_arm_m = 5.0f;
}
static void close_accelerometers(estimator_config_t *c)
{
    c->accel_b_m.z = c->accel_a_m.z - 0.005f;
}
static void long_holdoff(estimator_config_t *c)
{
    c->gate_holdoff_s = 2.5f;
}
static void long_gap(estimator_config_t *c)
{
    c->max_gap_s = 3.0f;
}
static void accel_limit_beyond_format(estimator_config_t *c)
{
    c->max_accel_mps2 = 300.0f;
}
static void rate_limit_beyond_format(estimator_config_t *c)
{
    c->max_rate_radps = 40.0f;
}
static void vanishing_corner(estimator_config_t *c)
{
    c->accel_filter_hz = 1e-30f;
}

static void test_format_limits(void **state)
{
    (void)state;
    const struct {
        config_change_t change;
        estimator_error_t expected;
    } cases[] = {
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

/* The float build's rule for an infinite dt before the first fit, for the format's clamp of
 * a huge one (an infinite one does not convert and is refused): it starts the motion again. */
static void test_clamped_dt_before_the_first_fit_stays_out_of_the_lever(void **state)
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
    (void)state;
    estimator_config_t config;
    estimator_config_default(&config);
    fx_estimator_t est;
    assert_int_equal(fx_estimator_init(&est, &config), ESTIMATOR_OK);
    estimator_sample_t sample = resting_sample(resting_theta);
    estimator_output_t out;
    for (int i = 0; i < 1500; i++) {
        step(&est, &sample, &out);
    }
    assert_true(out.flags & ESTIMATOR_FLAG_TRACKING);
    assert_false(est.lever.active);
    assert_false(est.angular_acceleration.primed);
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
           "mismatches %d\n",
           worst_rms, worst, flag_mismatch);
    assert_true(worst_rms <= 5e-5);
    assert_true(worst <= 1e-4);
    assert_in_range(flag_mismatch, 0, 4);
}

/* ---------------------------------------------------------------------------------------
 * Golden vectors: the fixed build against the float64 twin, and against the float build on
 * the same rows */

/* Steps the fixed build and, on the same sample, the float build, collecting how far apart
 * their joints are. */
typedef struct {
    fx_estimator_t fixed;
    estimator_t reference;
    double float_sq[7];
    double worst_joint_float;
} side_by_side_t;

static uint32_t side_by_side_step(void *context, const estimator_sample_t *sample,
                                  estimator_output_t *out)
{
    side_by_side_t *both = context;
    estimator_output_t float_out;
    uint32_t flags = step(&both->fixed, sample, out);
    estimator_update(&both->reference, sample, &float_out);
    for (int i = 0; i < 7; i++) {
        double e = (double)out->theta_rad[i] - (double)float_out.theta_rad[i];
        both->float_sq[i] += e * e;
        both->worst_joint_float = fmax(both->worst_joint_float, fabs(e));
    }
    return flags;
}

static void run_golden(const char *name)
{
    estimator_config_t config;
    estimator_config_default(&config);
    side_by_side_t *both = calloc(1, sizeof *both);
    assert_non_null(both);
    assert_int_equal(fx_estimator_init(&both->fixed, &config), ESTIMATOR_OK);
    assert_int_equal(estimator_init(&both->reference, &config), ESTIMATOR_OK);
    golden_score_t twin = golden_replay(name, side_by_side_step, both);
    double worst_float = 0.0;
    for (int i = 0; i < 7; i++) {
        worst_float = fmax(worst_float, sqrt(both->float_sq[i] / twin.rows));
    }
    printf("%s: fixed vs twin worst joint RMS %.3g rad, Q_s max %.3g rad; fixed vs float "
           "worst joint RMS %.3g rad, max %.3g rad; flag mismatches %d of %d\n",
           name, twin.worst_joint_rms_rad, twin.worst_qs_rad, worst_float, both->worst_joint_float,
           twin.flag_mismatches, twin.rows);
    free(both);
    /* Measured 3.4e-7 (fast) and 1.4e-6 rad (wall) against the twin, Q_s max 1.0e-6 and
     * 8.7e-6: nearer the twin than the float build (4.0e-6, 1.3e-5), since the quaternion,
     * covariance and fit carry 30 bits to float's 24. The bounds are 1.5x the worse of
     * the two sessions. Against the float build the difference is the float build's own
     * error (3.9e-6, 1.3e-5 rad RMS): bounded at 2e-5 rad, 0.0011 deg, where the bar
     * allows 0.05 deg. */
    if (!(twin.worst_joint_rms_rad <= 2.5e-6)) {
        fail_msg("%s: fixed vs twin worst joint RMS %.3g rad", name, twin.worst_joint_rms_rad);
    }
    if (!(twin.worst_qs_rad <= 1.5e-5)) {
        fail_msg("%s: fixed vs twin Q_s max %.3g rad", name, twin.worst_qs_rad);
    }
    if (!(worst_float <= 2e-5)) {
        fail_msg("%s: fixed vs float worst joint RMS %.3g rad", name, worst_float);
    }
    /* The gate's | |g| - 9.81 | threshold decides a few knife-edge samples differently. */
    assert_in_range(twin.flag_mismatches, 0, twin.rows / 200);
}

static void test_fast_golden_beside_the_float_build(void **state)
{
    (void)state;
    run_golden("fast.csv");
}

static void test_wall_golden_beside_the_float_build(void **state)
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
        cmocka_unit_test(test_format_limits),
        cmocka_unit_test(test_off_axis_points_are_accepted),
        cmocka_unit_test(test_largest_lever_runs_without_clamping),
        cmocka_unit_test(test_clamped_dt_before_the_first_fit_stays_out_of_the_lever),
        cmocka_unit_test(test_on_axis_points_leave_the_observer_alone),
        cmocka_unit_test(test_off_axis_swing_is_tracked),
        cmocka_unit_test(test_off_axis_mounted_swing_is_tracked),
        cmocka_unit_test(test_uncompensated_lever_costs_what_the_compensation_removes),
        cmocka_unit_test(test_off_axis_swing_follows_the_float_build),
        cmocka_unit_test(test_fast_golden_beside_the_float_build),
        cmocka_unit_test(test_wall_golden_beside_the_float_build),
        cmocka_unit_test(test_no_result_was_clamped),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
