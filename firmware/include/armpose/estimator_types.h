/* The estimator's configuration, sample, output and status word: shared by the float build
 * (estimator.c) and the fixed-point build (fixed/fixed_estimator.c), which read the same
 * configuration and produce the same flags. */
#ifndef ARMPOSE_ESTIMATOR_TYPES_H
#define ARMPOSE_ESTIMATOR_TYPES_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/check_result.h"
#include "armpose/quaternion.h"

typedef struct {
    /* Geometry (m): segment lengths, and the accelerometer points' positions in the
     * upper-arm frame (origin the shoulder centre, z along the humerus towards the
     * shoulder: a point d down the axis is (0, 0, -d)). Off the axis, the points feel the
     * arm's centripetal and tangential acceleration that the two-point combination does not
     * cancel: it is compensated from the gyros (angular_acceleration.h). */
    float upper_arm_m;
    float forearm_m;
    vec3_t accel_a_m;
    vec3_t accel_b_m;
    float gravity_mps2;
    /* Robot handle frame to hand frame: Q_H = hand_sample * handle_offset. */
    quat_t handle_offset;
    /* The patient in the robot's frame and the board on the patient. shoulder_m: the
     * shoulder centre in the robot base frame (the wrist arrives in that frame). mount: the
     * board frame to the upper-arm frame, v_arm = R(mount) v_board; the sensors' readings
     * are in board axes. Defaults: the origin and the identity, the paper's assumptions. */
    vec3_t shoulder_m;
    quat_t mount;

    /* Kalman filter (section 2.6, docs/method.md). */
    float rate_time_constant_s; /* tau of the Gauss-Markov rate model */
    float rate_sigma_radps;     /* stationary standard deviation of the rate */
    float bias_walk_radps_rthz; /* gyro bias random walk, rad/s/sqrt(s) */
    float quat_walk_rthz;       /* quaternion process noise per component, 1/sqrt(s) */
    float gyro_sigma_radps;     /* gyro measurement noise */
    /* How the Gauss-Newton attitude enters the filter: with the fit's own covariance
     * (J^T W J)^-1, which needs gn_*_sigma to be the real measurement noise, or, as in the
     * paper's eq 39, as a quaternion with attitude_sigma on every component. */
    bool attitude_noise_from_fit;
    float attitude_sigma; /* Gauss-Newton quaternion noise per component */
    float initial_rate_var;
    float initial_bias_var;
    float initial_quat_var;

    /* Gauss-Newton attitude (section 2.5). Rows are weighted by 1 / sigma. */
    uint32_t gn_iterations;         /* per sample, from the filter's prediction */
    uint32_t gn_initial_iterations; /* per start of the first-sample global fit */
    float gn_step_tolerance;        /* stop when the Gibbs step is below this */
    float gn_damping;               /* Levenberg term relative to the trace of J^T J */
    float gn_gravity_sigma_mps2;
    float gn_wrist_sigma_m;

    /* Saturation gate (docs/method.md): no attitude update while either accelerometer is
     * near its range, a gyro is near its range, or | |g| - gravity | exceeds the threshold,
     * and for the hold-off after. */
    bool gate_enabled;
    float accel_range_mps2;
    float gyro_range_radps;
    float saturation_fraction; /* of the range, where a reading counts as saturated */
    float gravity_gate_mps2;
    float gate_holdoff_s;

    /* Bandwidth of the angular acceleration estimate behind the lever-arm compensation. */
    float angular_accel_bandwidth_hz;

    /* First-order output filters of the sensors, inverted before fusion; 0 disables. */
    float accel_filter_hz;
    float gyro_filter_hz;

    /* Input rejection (per sample, the filter state is untouched). */
    float max_accel_mps2;
    float max_rate_radps;
    float hand_norm_tolerance; /* | |q| - 1 | above this rejects the sample */
    float min_wrist_distance_m;
    /* A wrist no arm reaches, or a move no wrist makes, is a corrupt pose: such a sample is
     * rejected, never fitted. Farther than upper_arm_m + forearm_m + wrist_reach_margin_m
     * from the shoulder, or moved by more than max_wrist_speed_mps * dt +
     * ESTIMATOR_WRIST_SLACK_M since the previous accepted sample. */
    float wrist_reach_margin_m;
    float max_wrist_speed_mps;
    float max_gap_s; /* a longer gap between samples restarts the estimator */

    float settle_time_s; /* INITIALISING for this long after the first fit */
    /* Model mismatch (a slipped band, a moved shoulder): the attitude fit's cost, 1/2 of
     * its weighted squared residual (about 1.5 when the model holds: three degrees of
     * freedom left of six measurements), each sample's clipped at three times the
     * threshold, low-passed with this time constant; above the threshold MODEL_MISMATCH is
     * set, and cleared below half of it. */
    float mismatch_cost_threshold;
    float mismatch_time_constant_s;
    float gimbal_flag_rad; /* theta2 or theta6 within this of 0 or pi is flagged */
} estimator_config_t;

/* Samples closer together than this are rejected (their time is carried to the next): at
 * 10 kHz, ten times the board's rate, and what keeps the sensor filters' inversion
 * well-conditioned (estimator_types.c). */
#define ESTIMATOR_MIN_DT_S 1e-4f
/* Plausible human segment lengths, for upper_arm_m and forearm_m. */
#define ESTIMATOR_MIN_SEGMENT_M 0.1f
#define ESTIMATOR_MAX_SEGMENT_M 0.6f
/* How far from the robot's origin the shoulder centre may be. */
#define ESTIMATOR_MAX_SHOULDER_M 1.0f
/* How far off the humeral axis an accelerometer point may be: a band on a large arm. */
#define ESTIMATOR_MAX_RADIAL_OFFSET_M 0.15f
/* The robot's wrist noise many times over, on top of the speed bound of a wrist move. */
#define ESTIMATOR_WRIST_SLACK_M 1e-3f

typedef enum {
    ESTIMATOR_OK = 0,
    ESTIMATOR_ERROR_NULL,
    ESTIMATOR_ERROR_NOT_FINITE,
    ESTIMATOR_ERROR_GEOMETRY,
    ESTIMATOR_ERROR_TUNING,
    ESTIMATOR_ERROR_GATE,
    ESTIMATOR_ERROR_FILTER,
    ESTIMATOR_ERROR_LIMITS
} estimator_error_t;

/* Status word of a sample. Exactly one of INITIALISING and TRACKING is set once the first
 * good sample has arrived; the others qualify it. */
enum {
    ESTIMATOR_FLAG_INITIALISING = 1u << 0,
    ESTIMATOR_FLAG_TRACKING = 1u << 1,
    ESTIMATOR_FLAG_GYRO_ONLY = 1u << 2,          /* gate active: no attitude update */
    ESTIMATOR_FLAG_WRIST_OUT_OF_REACH = 1u << 3, /* eq 12 argument clipped */
    ESTIMATOR_FLAG_GIMBAL_THETA2 = 1u << 4,
    ESTIMATOR_FLAG_GIMBAL_THETA6 = 1u << 5,
    ESTIMATOR_FLAG_INPUT_REJECTED = 1u << 6, /* output repeats the last good posture */
    ESTIMATOR_FLAG_ACCEL_SATURATED = 1u << 7,
    ESTIMATOR_FLAG_GYRO_SATURATED = 1u << 8,
    ESTIMATOR_FLAG_RESTARTED = 1u << 9,      /* gap longer than max_gap_s */
    ESTIMATOR_FLAG_POSE_STALE = 1u << 10,    /* input said so: gyro-only, see below */
    ESTIMATOR_FLAG_MODEL_MISMATCH = 1u << 11 /* the measurements stopped fitting */
};

/* Stages of a step, for ESTIMATOR_PROFILE_STAGE (see estimator.c). */
typedef enum {
    ESTIMATOR_STAGE_INPUT = 0, /* checks, filter inversion, eq 5, eq 12 */
    ESTIMATOR_STAGE_PREDICT,   /* rate prediction and attitude propagation */
    ESTIMATOR_STAGE_UPDATE,    /* gyro and attitude measurement updates */
    ESTIMATOR_STAGE_GAUSS_NEWTON,
    ESTIMATOR_STAGE_POSTURE,
    ESTIMATOR_STAGE_COUNT
} estimator_stage_t;

/* Input-only bits of estimator_sample_t.sensor_flags. GYRO_*_UNUSABLE: the gyro axes a
 * front end could not measure (a faulted rate or REF channel); they stay out of the update
 * whatever they read. POSE_STALE: wrist and hand are the last pose the robot sent, older
 * than the application's timeout; they still give the elbow and hand joints, but the
 * attitude is not updated from them (gyro-only, POSE_STALE in the output), and the
 * estimator does not start on such a sample. */
enum {
    ESTIMATOR_INPUT_GYRO_X_UNUSABLE = 1u << 16,
    ESTIMATOR_INPUT_GYRO_Y_UNUSABLE = 1u << 17,
    ESTIMATOR_INPUT_GYRO_Z_UNUSABLE = 1u << 18,
    ESTIMATOR_INPUT_POSE_STALE = 1u << 19
};

typedef struct {
    float dt_s;          /* time since the previous sample; ignored on the first */
    vec3_t gyro_radps;   /* body rates, board axes */
    vec3_t accel_a_mps2; /* specific force at point A, board axes */
    vec3_t accel_b_mps2;
    vec3_t wrist_m;        /* wrist position, robot base frame */
    quat_t hand;           /* robot handle orientation, base frame */
    uint32_t sensor_flags; /* ESTIMATOR_FLAG_*_SATURATED, ESTIMATOR_INPUT_* from a front end */
} estimator_sample_t;

typedef struct {
    quat_t qs; /* upper arm in base */
    quat_t qe; /* forearm in upper arm, eq 40 */
    quat_t qw; /* hand in forearm, eq 41 */
    float theta_rad[7];
    vec3_t gyro_bias_radps; /* board axes */
    uint32_t flags;
} estimator_output_t;

/* The first rule a configuration breaks: which member, and the rule in words. */
typedef struct {
    estimator_error_t error;
    const char *field; /* the estimator_config_t member; NULL when OK */
    const char *rule;  /* e.g. "must be within [0.1, 0.6] m" */
} estimator_config_fault_t;

void estimator_config_default(estimator_config_t *config);
/* Checks every field (finite, in range, d_A != d_B, ...); fault (may be NULL) gets the first
 * rule broken. The rules of both arithmetics; estimator_validate (estimator.h) adds those of
 * the build's. */
ARMPOSE_CHECK_RESULT
estimator_error_t estimator_config_check(const estimator_config_t *config,
                                         estimator_config_fault_t *fault);
estimator_error_t estimator_config_validate(const estimator_config_t *config);
const char *estimator_error_string(estimator_error_t error);

#endif
