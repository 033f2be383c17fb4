#include "estimator_scenarios.h"

#include <math.h>

#include "resting_arm.h"
#include "test_support.h"

#define DEG_RAD 0.0174532925199432958

void scenario_mounted_board_converges(scenario_step_t step, void *estimator)
{
    estimator_sample_t sample = resting_sample_mounted(resting_theta, resting_mount,
                                                       resting_shoulder);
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
    estimator_sample_t sample = resting_sample_mounted(resting_theta, slipped,
                                                       (vec3_t){0.0f, 0.0f, 0.0f});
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
