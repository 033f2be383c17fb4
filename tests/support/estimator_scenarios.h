/* Scenarios both arithmetics' estimator tests run unchanged: each drives an estimator
 * through a step function of the caller's (estimator_update, or the fixed-point update
 * across the float boundary) and checks what both builds promise. The estimator is
 * tracking the resting arm (resting_arm.h) unless the scenario says otherwise. */
#ifndef ARMPOSE_ESTIMATOR_SCENARIOS_H
#define ARMPOSE_ESTIMATOR_SCENARIOS_H

#include "armpose/estimator_types.h"

typedef uint32_t (*scenario_step_t)(void *estimator, const estimator_sample_t *sample,
                                    estimator_output_t *out);

/* Initialised with resting_mount and resting_shoulder, not yet stepped: it converges to
 * the resting posture, the bias in the board's axes. */
void scenario_mounted_board_converges(scenario_step_t step, void *estimator);
/* The band slips 5 deg about the humerus: MODEL_MISMATCH after 122 ms; put back, clear. */
void scenario_slipped_board_is_flagged(scenario_step_t step, void *estimator);
/* The wrist 0.1 m closer at once: refused for 9 samples (10 m/s * 9 ms + 1 mm short of
 * it), accepted on the 10th. */
void scenario_wrist_move_is_accepted_once_time_allows_it(scenario_step_t step, void *estimator);
/* 0.3 s of stale poses, then a fresh one 0.2 m away: accepted at once. */
void scenario_fresh_pose_after_stale_stretch(scenario_step_t step, void *estimator);
/* Rate steps with the gate closed: the output's qs stays unit within tolerance. */
void scenario_gyro_only_steps_stay_unit(scenario_step_t step, void *estimator, float tolerance);

/* Accelerometer points off the humeral axis, compensated for their lever (both builds). */
#define SCENARIO_OFF_AXIS_X_M 0.03f
#define SCENARIO_OFF_AXIS_Y_M 0.035f
/* The default configuration with both points 4.6 cm off the axis, at
 * (SCENARIO_OFF_AXIS_X_M, SCENARIO_OFF_AXIS_Y_M) beside their default distances, and no
 * output filters to invert (the swing's readings are unfiltered). */
void scenario_off_axis_config(estimator_config_t *config);
/* Sample k (t = k ms) of the resting arm swinging about the vertical through the shoulder,
 * theta1 = resting + 0.5 sin(2 pi t) rad (1 Hz: to 3.1 rad/s and 19.7 rad/s^2, a brisk
 * reach), read by the points of scenario_off_axis_config (gravity plus alpha x p +
 * omega x (omega x p) at each, 0.2 to 0.9 m/s^2 beside the axis' part) on a board turned
 * by mount (its readings in board axes), the gyro biased by resting_bias; theta (may be
 * NULL) gets the true posture. */
estimator_sample_t scenario_off_axis_swing_sample(int k, quat_t mount, float theta[7]);
/* Initialised with scenario_off_axis_config and the same mount (or with the points told as
 * if on the axis), not yet stepped: 4 s of the swing. Returns the worst error of any joint
 * over the last 2 s, wrapped (rad), after checking that every sample was taken and that
 * the estimator was tracking. */
double scenario_off_axis_swing_worst_error(scenario_step_t step, void *estimator, quat_t mount);
/* The same, tracked: the worst joint error within bound_rad. */
void scenario_off_axis_swing_is_tracked(scenario_step_t step, void *estimator, quat_t mount,
                                        double bound_rad);

#endif
