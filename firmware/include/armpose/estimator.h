/* armpose estimator: whole-arm posture from upper-arm gyros and two-point accelerometers
 * plus the robot's hand pose (Mihelj 2006 with the corrections of docs/method.md).
 *
 * Portable C99, float (or fixed point: ARMPOSE_ARITH_FIXED below), no allocation, no
 * globals: the caller owns the state. One call of estimator_update per sample (1 kHz on the
 * board). */
#ifndef ARMPOSE_ESTIMATOR_H
#define ARMPOSE_ESTIMATOR_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/estimator_types.h"

#ifdef ARMPOSE_ARITH_FIXED
/* The fixed-point build (make ARITH=fixed): the same API over fixed/fixed_estimator.h, in
 * fixed/estimator_on_fixed.c, so the application, the host replay and the tests link either
 * build unchanged. */
#include "armpose/fixed/fixed_estimator.h"

typedef struct {
    fx_estimator_t fixed;
} estimator_t;
#else
#include "armpose/angular_acceleration.h"
#include "armpose/attitude_gauss_newton.h"
#include "armpose/check_result.h"
#include "armpose/ekf.h"
#include "armpose/posture.h"
#include "armpose/sensor_filter.h"
#include "armpose/supervision.h"
#include "armpose/two_point_gravity.h"

typedef struct {
    estimator_config_t config;
    /* Derived at init. */
    two_point_gravity_t gravity;
    attitude_solver_t solver;
    ekf_process_noise_t process_noise;
    float gimbal_sine;
    quat_t mount_inverse;        /* upper arm to board: Q_s = Q_board * mount_inverse */
    vec3_t lever_board_m;        /* the points' offset from the axis, board axes */
    float lever_length_m;        /* 0: the points on the axis, nothing to compensate */
    float gravity_variance;      /* gn_gravity_sigma_mps2^2 */
    float max_wrist_distance_m;  /* upper_arm_m + forearm_m + wrist_reach_margin_m */
    float mismatch_rate;         /* 1 / mismatch_time_constant_s */
    float mismatch_clip;         /* 3 * mismatch_cost_threshold */
    float accel_saturation_mps2; /* saturation_fraction of each range */
    float gyro_saturation_radps;
    float gyro_variance;
    float attitude_variance;
    /* Run time. */
    ekf_t ekf;
    sensor_filter_inverse_t accel_a_filter;
    sensor_filter_inverse_t accel_b_filter;
    sensor_filter_inverse_t gyro_filter;
    angular_acceleration_t angular_acceleration;
    posture_t posture;         /* of the last good sample: the output while rejecting */
    supervision_t supervision; /* the last good sample's flags and gyro axes */
    float pending_dt_s;        /* time of rejected samples, carried to the next good one */
    vec3_t last_wrist_m;       /* of the last accepted fresh pose, for the speed bound */
    float wrist_age_s;         /* time since it, over accepted stale poses */
    float gate_remaining_s;
    float time_since_start_s;
    float mismatch_level; /* low-passed fit cost */
    bool mismatch;
    bool started;
} estimator_t;
#endif

/* The rules this build's arithmetic sets for a configuration (estimator_config_check, and in
 * the fixed-point build its formats' limits); fault (may be NULL) gets the first broken. */
ARMPOSE_CHECK_RESULT
estimator_error_t estimator_validate(const estimator_config_t *config,
                                     estimator_config_fault_t *fault);
/* Validates the configuration and resets the state; on error the state is left unusable. */
ARMPOSE_CHECK_RESULT
estimator_error_t estimator_init(estimator_t *estimator, const estimator_config_t *config);
/* Restart from the next sample, keeping the configuration. */
void estimator_reset(estimator_t *estimator);
/* One sample in, one posture out; returns the output's flags. Never produces a non-finite
 * output: a rejected sample repeats the last good posture with INPUT_REJECTED set. */
uint32_t estimator_update(estimator_t *estimator, const estimator_sample_t *sample,
                          estimator_output_t *output);
/* Whether the next sample continues a fit (false before the first, after a restart). */
bool estimator_started(const estimator_t *estimator);

#endif
