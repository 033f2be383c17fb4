#include "estimator_scenarios.h"

#include <math.h>
#include <stdio.h>

#include "armpose/arm_kinematics.h"
#include "resting_arm.h"
#include "test_support.h"

#define DEG_RAD 0.0174532925199432958
#define TWO_PI 6.28318530717958647692
#define SWING_AMPLITUDE_RAD 0.5
#define SWING_HZ 1.0

void scenario_mounted_board_converges(scenario_step_t step, void *estimator)
{
    estimator_sample_t sample =
        resting_sample_mounted(resting_theta, resting_mount, resting_shoulder);
    estimator_output_t out;
    for (int i = 0; i < 3500; i++) {
        step(estimator, &sample, &out);
    }
    assert_int_equal(out.flags, ESTIMATOR_FLAG_TRACKING);
    /* As the ideal mounting's: noiseless data, the truth up to float rounding of the fit. */
    for (int i = 0; i < 7; i++) {
        assert_near(out.theta_rad[i], resting_theta[i], 2e-5f);
    }
    assert_vec3_near(out.gyro_bias_radps, resting_bias, 2e-4f);
}

void scenario_slipped_board_is_flagged(scenario_step_t step, void *estimator)
{
    const quat_t slipped = test_quat_axis_angle((vec3_t){0.0f, 0.0f, 1.0f}, 5.0 * DEG_RAD);
    estimator_sample_t sample =
        resting_sample_mounted(resting_theta, slipped, (vec3_t){0.0f, 0.0f, 0.0f});
    estimator_output_t out;
    int flagged_at = -1;
    for (int i = 0; i < 1000 && flagged_at < 0; i++) {
        if (step(estimator, &sample, &out) & ESTIMATOR_FLAG_MODEL_MISMATCH) {
            flagged_at = i;
        }
    }
    /* Every sample's cost is far above the clip, 3 x 10: the level crosses 10 at
     * 0.3 s ln(3/2) = 122 ms. */
    assert_in_range(flagged_at, 118, 124);
    /* A rejected sample says nothing against the mismatch: the bit stays. */
    estimator_sample_t rejected = sample;
    rejected.gyro_radps.x = NAN;
    assert_int_equal(step(estimator, &rejected, &out), ESTIMATOR_FLAG_TRACKING |
                                                           ESTIMATOR_FLAG_INPUT_REJECTED |
                                                           ESTIMATOR_FLAG_MODEL_MISMATCH);
    sample = resting_sample(resting_theta);
    uint32_t flags = 0;
    for (int i = 0; i < 3000; i++) {
        flags = step(estimator, &sample, &out);
    }
    assert_false(flags & ESTIMATOR_FLAG_MODEL_MISMATCH);
}

void scenario_wrist_move_is_accepted_once_time_allows_it(scenario_step_t step, void *estimator)
{
    estimator_sample_t moved = resting_sample(resting_theta);
    float reach = vec3_norm(moved.wrist_m);
    moved.wrist_m = vec3_scale(moved.wrist_m, (reach - 0.1f) / reach);
    estimator_output_t out;
    for (int i = 1; i <= 9; i++) {
        assert_int_equal(step(estimator, &moved, &out),
                         ESTIMATOR_FLAG_TRACKING | ESTIMATOR_FLAG_INPUT_REJECTED);
    }
    assert_false(step(estimator, &moved, &out) & ESTIMATOR_FLAG_INPUT_REJECTED);
}

void scenario_fresh_pose_after_stale_stretch(scenario_step_t step, void *estimator)
{
    estimator_sample_t stale = resting_sample(resting_theta);
    stale.sensor_flags = ESTIMATOR_INPUT_POSE_STALE;
    estimator_output_t out;
    for (int i = 0; i < 300; i++) {
        assert_false(step(estimator, &stale, &out) & ESTIMATOR_FLAG_INPUT_REJECTED);
    }
    estimator_sample_t fresh = resting_sample(resting_theta);
    float reach = vec3_norm(fresh.wrist_m);
    fresh.wrist_m = vec3_scale(fresh.wrist_m, (reach - 0.2f) / reach);
    assert_false(step(estimator, &fresh, &out) & ESTIMATOR_FLAG_INPUT_REJECTED);
}

void scenario_gyro_only_steps_stay_unit(scenario_step_t step, void *estimator, float tolerance)
{
    estimator_sample_t sample = resting_sample(resting_theta);
    sample.sensor_flags = ESTIMATOR_FLAG_ACCEL_SATURATED;
    estimator_output_t out;
    for (int i = 0; i < 20; i++) {
        sample.gyro_radps.x = i % 2 == 0 ? 2.0f : -2.0f;
        uint32_t flags = step(estimator, &sample, &out);
        assert_true(flags & ESTIMATOR_FLAG_GYRO_ONLY);
        assert_near(quat_norm(out.qs), 1.0f, tolerance);
    }
}

void scenario_off_axis_config(estimator_config_t *config)
{
    estimator_config_default(config);
    config->accel_a_m.x = SCENARIO_OFF_AXIS_X_M;
    config->accel_a_m.y = SCENARIO_OFF_AXIS_Y_M;
    config->accel_b_m.x = SCENARIO_OFF_AXIS_X_M;
    config->accel_b_m.y = SCENARIO_OFF_AXIS_Y_M;
    config->accel_filter_hz = 0.0f;
    config->gyro_filter_hz = 0.0f;
}

/* The specific force at p (upper-arm axes, the shoulder fixed): R^T [0, 0, +g] plus the
 * rigid body's alpha x p + omega x (omega x p). */
static vec3_t point_reading(vec3_t gravity, vec3_t omega, vec3_t alpha, vec3_t p)
{
    return vec3_add(gravity,
                    vec3_add(vec3_cross(alpha, p), vec3_cross(omega, vec3_cross(omega, p))));
}

estimator_sample_t scenario_off_axis_swing_sample(int k, quat_t mount, float theta[7])
{
    const double t = 1e-3 * (double)k, w = TWO_PI * SWING_HZ;
    float angles[7];
    for (int i = 0; i < 7; i++) {
        angles[i] = resting_theta[i];
    }
    angles[0] += (float)(SWING_AMPLITUDE_RAD * sin(w * t));
    if (theta != NULL) {
        for (int i = 0; i < 7; i++) {
            theta[i] = angles[i];
        }
    }
    arm_pose_t pose = arm_forward(angles, 0.30f, 0.27f);
    /* theta1 turns the arm about the robot's vertical: the body rate and its derivative
     * are that axis' in upper-arm axes (the derivative of R^T has no part along omega). */
    const vec3_t omega = quat_rotate_inverse(
        pose.qs, (vec3_t){0.0f, 0.0f, (float)(SWING_AMPLITUDE_RAD * w * cos(w * t))});
    const vec3_t alpha = quat_rotate_inverse(
        pose.qs, (vec3_t){0.0f, 0.0f, (float)(-SWING_AMPLITUDE_RAD * w * w * sin(w * t))});
    const vec3_t gravity = quat_rotate_inverse(pose.qs, (vec3_t){0.0f, 0.0f, 9.81f});
    estimator_config_t c;
    scenario_off_axis_config(&c);
    return (estimator_sample_t){
        .dt_s = 1e-3f,
        .gyro_radps = vec3_add(quat_rotate_inverse(mount, omega), resting_bias),
        .accel_a_mps2 =
            quat_rotate_inverse(mount, point_reading(gravity, omega, alpha, c.accel_a_m)),
        .accel_b_mps2 =
            quat_rotate_inverse(mount, point_reading(gravity, omega, alpha, c.accel_b_m)),
        .wrist_m = pose.wrist_m,
        .hand = pose.qh,
    };
}

double scenario_off_axis_swing_worst_error(scenario_step_t step, void *estimator, quat_t mount)
{
    double worst = 0.0;
    estimator_output_t out;
    for (int k = 0; k <= 4000; k++) {
        float truth[7];
        estimator_sample_t sample = scenario_off_axis_swing_sample(k, mount, truth);
        uint32_t flags = step(estimator, &sample, &out);
        assert_false(flags & ESTIMATOR_FLAG_INPUT_REJECTED);
        if (k < 2000) {
            continue;
        }
        assert_true(flags & ESTIMATOR_FLAG_TRACKING);
        for (int i = 0; i < 7; i++) {
            double d = remainder((double)out.theta_rad[i] - (double)truth[i], TWO_PI);
            worst = fmax(worst, fabs(d));
        }
    }
    return worst;
}

void scenario_off_axis_swing_is_tracked(scenario_step_t step, void *estimator, quat_t mount,
                                        double bound_rad)
{
    double worst = scenario_off_axis_swing_worst_error(step, estimator, mount);
    printf("off-axis swing: worst joint error %.3g rad (bound %.3g)\n", worst, bound_rad);
    if (!(worst <= bound_rad)) {
        fail_msg("off-axis swing: worst joint error %.3g rad, bound %.3g", worst, bound_rad);
    }
}
