/* The estimator of estimator.c in fixed point (ARITH=fixed): the same pipeline, step order,
 * flags and rejection rules on the Q formats of fixed_point.h, for Cortex-M0+/M3 parts
 * without an FPU. Configuration stays the float estimator_config_t: it is converted once at
 * init (a few soft-float operations), and values the Q formats cannot hold are refused
 * there with the same error codes.
 *
 * Portable C99, no allocation, no globals: the caller owns the state. */
#ifndef ARMPOSE_FIXED_ESTIMATOR_H
#define ARMPOSE_FIXED_ESTIMATOR_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/check_result.h"
#include "armpose/estimator_types.h"
#include "armpose/fixed/fixed_attitude.h"
#include "armpose/fixed/fixed_ekf.h"
#include "armpose/fixed/fixed_lever.h"
#include "armpose/fixed/fixed_point.h"
#include "armpose/fixed/fixed_posture.h"
#include "armpose/supervision.h"

/* Input-only bit of fx_estimator_sample_t.sensor_flags, beside ESTIMATOR_INPUT_*: a value of
 * the sample did not fit its Q format (or, converted from float, was not finite). The sample
 * is rejected like a non-finite one in the float build. */
enum {
    FX_ESTIMATOR_INPUT_UNREPRESENTABLE = 1u << 24
};

typedef struct {
    fx_time_t dt;      /* Q1.30 s since the previous sample; ignored on the first */
    fx_vec3_t gyro;    /* Q5.26 rad/s */
    fx_vec3_t accel_a; /* Q8.23 m/s^2 */
    fx_vec3_t accel_b;
    fx_vec3_t wrist;       /* Q4.27 m, base */
    fx_quat_t hand;        /* Q1.30, robot handle in base */
    uint32_t sensor_flags; /* as estimator_sample_t's, plus FX_ESTIMATOR_INPUT_UNREPRESENTABLE */
} fx_estimator_sample_t;

typedef struct {
    fx_quat_t qs;
    fx_quat_t qe;
    fx_quat_t qw;
    int32_t theta[7];    /* Q5.26 rad */
    fx_vec3_t gyro_bias; /* Q5.26 rad/s */
    uint32_t flags;      /* ESTIMATOR_FLAG_* */
} fx_estimator_output_t;

/* Inversion of a first-order output filter (sensor_filter.c), one per sensor. */
typedef struct {
    fx_scaled_t inverse_time_constant; /* 1 / tau; zero mantissa: disabled */
    fx_time_t cached_dt;
    fx_unit_t decay; /* a = exp(-dt / tau) */
    int32_t gain;    /* 1 / (1 - a) = gain * 2^-gain_frac */
    int gain_frac;
    fx_vec3_t previous;
    bool primed;
} fx_filter_inverse_t;

typedef struct {
    /* Derived at init from the float configuration. */
    fx_arm_geometry_t arm;
    fx_attitude_solver_t solver;
    fx_ekf_process_noise_t process_noise;
    int32_t gravity_weight_a; /* eq 5 weights, Q4.27 */
    int32_t gravity_weight_b;
    fx_lever_t lever;             /* p_r, board axes (inactive on the axis) */
    fx_scaled_t lever_error_sq;   /* (LEVER_ALPHA_ERROR |p_r|)^2, m^2 */
    fx_scaled_t gravity_variance; /* gn_gravity_sigma_mps2^2 */
    uint64_t gravity_low_sq;      /* Q16.46, the band of |g|^2 the gate lets through */
    uint64_t gravity_high_sq;
    fx_quat_t handle_offset;
    fx_vec3_t shoulder;           /* Q4.27 m, robot base frame */
    fx_quat_t mount;              /* board to upper arm */
    fx_unit_t mount_matrix[3][3]; /* R(mount), which turns the wrist model every step */
    bool mount_is_identity;
    bool handle_offset_is_identity;
    fx_scaled_t gyro_variance;
    fx_scaled_t attitude_variance;
    fx_scaled_t initial_rate_var;
    fx_scaled_t initial_bias_var;
    fx_scaled_t initial_quat_var;
    uint64_t max_accel_sq;   /* Q16.46 */
    uint64_t max_rate_sq;    /* Q10.52 */
    uint64_t min_wrist_sq;   /* Q8.54 */
    uint64_t max_wrist_sq;   /* (upper_arm_m + forearm_m + reach margin)^2 */
    int64_t max_wrist_speed; /* Q16 m/s */
    int64_t wrist_slack;     /* Q27 m */
    fx_time_t min_dt;
    uint64_t hand_norm_sq_low; /* Q2.60 / 4, the accepted band of |q|^2 */
    uint64_t hand_norm_sq_high;
    fx_time_t max_gap;
    fx_accel_t accel_saturation;
    fx_rate_t gyro_saturation;
    fx_time_t gate_holdoff;
    int64_t settle_time; /* Q33.30 s */
    fx_unit_t gimbal_sine;
    uint32_t gn_iterations;
    uint32_t gn_initial_iterations;
    bool gate_enabled;
    bool attitude_noise_from_fit;
    /* Run time. */
    fx_ekf_t ekf;
    fx_filter_inverse_t accel_a_filter;
    fx_filter_inverse_t accel_b_filter;
    fx_filter_inverse_t gyro_filter;
    fx_angular_acceleration_t angular_acceleration;
    fx_posture_t posture;      /* of the last good sample */
    supervision_t supervision; /* the last good sample's flags and gyro axes */
    fx_time_t pending_dt;
    fx_vec3_t last_wrist; /* of the last accepted fresh pose */
    fx_time_t wrist_age;  /* time since it, over accepted stale poses */
    fx_time_t gate_remaining;
    int64_t time_since_start;   /* Q33.30 s */
    int32_t mismatch_level;     /* low-passed fit cost, Q16.15 */
    int32_t mismatch_threshold; /* Q16.15 */
    int64_t mismatch_rate;      /* 1 / time constant, Q16 1/s */
    bool mismatch;
    bool started;
} fx_estimator_t;

/* estimator_config_check, then the Q formats' limits: eq 5 weights below 16, max_gap_s and
 * gate_holdoff_s below 2 s, max_accel_mps2 below 256, max_rate_radps below 32. Points off
 * the humeral axis are compensated as in the float build (fixed_lever.h). Unlike the float
 * build, the gyro update renormalises the quaternion (its products need a unit one), so the
 * state check after a step catches the format's rails rather than a drift. */
ARMPOSE_CHECK_RESULT
estimator_error_t fx_estimator_config_check(const estimator_config_t *config,
                                            estimator_config_fault_t *fault);
/* Validates the configuration (fx_estimator_config_check) and resets the state. */
ARMPOSE_CHECK_RESULT
estimator_error_t fx_estimator_init(fx_estimator_t *estimator, const estimator_config_t *config);
void fx_estimator_reset(fx_estimator_t *estimator);
uint32_t fx_estimator_update(fx_estimator_t *estimator, const fx_estimator_sample_t *sample,
                             fx_estimator_output_t *output);

/* The float boundary (host replay, tests, a float front end): values rounded to nearest;
 * a non-finite or out-of-format value sets FX_ESTIMATOR_INPUT_UNREPRESENTABLE. */
void fx_estimator_sample_from_float(const estimator_sample_t *sample, fx_estimator_sample_t *out);
void fx_estimator_output_to_float(const fx_estimator_output_t *output, estimator_output_t *out);

#endif
