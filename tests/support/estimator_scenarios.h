/* Scenarios both arithmetics' estimator tests run unchanged: each drives an estimator
 * through a step function of the caller's (estimator_update, or the fixed-point update
 * across the float boundary) and checks what both builds promise. The estimator is
 * tracking the resting arm (resting_arm.h) unless the scenario says otherwise. */
#ifndef ARMPOSE_ESTIMATOR_SCENARIOS_H
#define ARMPOSE_ESTIMATOR_SCENARIOS_H

#include "estimator_types.h"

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

#endif
