/* Per-patient calibration from a minute of ordinary reaching (docs/calibration.md).
 *
 * The estimator's parameters that a tape measure and a strap cannot give, fitted to one
 * session: the shoulder centre, both segment lengths, the board's mounting rotation, the
 * accelerometer points' positions, the gyro bias, and the IMU's lag behind the robot's pose.
 * The upper arm's attitude at each instant is not a parameter: at every instant the gravity
 * direction (board) and the wrist direction (robot) fix it up to one scalar, the angle between
 * the two, which the parameters must reproduce (calibration_add collects, calibration_solve
 * fits). Portable C99, float, no allocation: the caller owns a calibration_t of
 * sizeof(calibration_t) bytes (CALIBRATION_CAPACITY windows). */
#ifndef ARMPOSE_CALIBRATION_H
#define ARMPOSE_CALIBRATION_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/check_result.h"
#include "armpose/estimator_types.h"
#include "armpose/sensor_filter.h"

/* Samples are averaged over windows of this length; at 20 Hz a minute is 1,200 windows. */
#define CALIBRATION_WINDOW_S 0.05f
#ifndef CALIBRATION_CAPACITY
#define CALIBRATION_CAPACITY 1280u /* 64 s */
#endif
/* Less movement than this is refused outright (the fit needs about 30 s). */
#define CALIBRATION_MIN_DURATION_S 30.0f

/* One window's means (board axes for the sensors, robot frame for the wrist). */
typedef struct {
    vec3_t wrist_m;
    vec3_t accel_a_mps2;
    vec3_t accel_b_mps2;
    vec3_t rotation_rad; /* the gyro's rotation over the window, bias included */
    float duration_s;
    bool follows_previous; /* no gap between this window and the one before */
} calibration_window_t;

typedef struct {
    float upper_arm_m;
    float forearm_m;
    vec3_t shoulder_m;
    quat_t mount;
    vec3_t accel_a_m;
    vec3_t accel_b_m;
    vec3_t gyro_bias_radps;
    float time_offset_s; /* how much later the IMU's readings are than the pose */
} calibration_parameters_t;

/* Why a fit is not good enough to use (calibration_result_t.reasons). */
enum {
    CALIBRATION_TOO_SHORT = 1u << 0, /* fewer than CALIBRATION_MIN_DURATION_S */
    CALIBRATION_NOT_CONVERGED = 1u << 1,
    CALIBRATION_RESIDUAL_HIGH = 1u << 2, /* the model does not fit the session */
    CALIBRATION_WEAK_SHOULDER = 1u << 3,
    CALIBRATION_WEAK_UPPER_ARM = 1u << 4,
    CALIBRATION_WEAK_FOREARM = 1u << 5,
    CALIBRATION_WEAK_MOUNT = 1u << 6,
    CALIBRATION_WEAK_POINTS = 1u << 7,
    CALIBRATION_WEAK_BIAS = 1u << 8,
    CALIBRATION_IMPLAUSIBLE = 1u << 9, /* the result breaks the estimator's rules */
    CALIBRATION_TRUNCATED = 1u << 10   /* longer than the capacity: the rest unused */
};
#define CALIBRATION_REASON_COUNT 11u

typedef struct {
    calibration_parameters_t value;
    calibration_parameters_t uncertainty; /* one standard deviation of each */
    uint32_t reasons;                     /* 0: good */
    uint32_t samples_used;
    uint32_t windows_used;
    uint32_t iterations;
    float residual_rad; /* RMS of the angle consistency residual */
} calibration_result_t;

typedef struct {
    estimator_config_t nominal; /* the start, and the limits and filters of the sensors */
    sensor_filter_inverse_t accel_a_filter;
    sensor_filter_inverse_t accel_b_filter;
    sensor_filter_inverse_t gyro_filter;
    /* The window being collected. */
    vec3_t sum_wrist;
    vec3_t sum_accel_a;
    vec3_t sum_accel_b;
    quat_t rotation;
    float duration_s;
    uint32_t count;
    bool window_follows;
    bool started;
    float collected_s; /* the closed windows' durations, summed as they close */
    uint32_t samples_used;
    uint32_t samples_dropped; /* arrived once the windows were full */
    uint32_t window_count;
    calibration_window_t windows[CALIBRATION_CAPACITY];
} calibration_t;

/* Starts an empty collection; the nominal configuration must pass estimator_config_check. */
ARMPOSE_CHECK_RESULT
estimator_error_t calibration_initialise(calibration_t *calibration,
                                         const estimator_config_t *nominal);
/* One sample (dt_s as for estimator_update). False when it was not used: a reading near a
 * range, a stale or non-finite pose, a gap (which also ends the window), or a full store. */
bool calibration_add(calibration_t *calibration, const estimator_sample_t *sample);
/* Seconds of movement collected so far. */
float calibration_collected_s(const calibration_t *calibration);
/* Fits the collection (the windows are kept: solve may run again). The result is filled in
 * either way; reasons says whether it is usable. */
void calibration_solve(calibration_t *calibration, calibration_result_t *result);
/* Usable: no reason but CALIBRATION_TRUNCATED (which only says what was left out). */
bool calibration_good(const calibration_result_t *result);
/* The same, calling tick (if not NULL) before every pass over the windows: a board keeps its
 * watchdog fed and its bus alive through a fit that takes seconds. */
typedef void (*calibration_tick_t)(void *context);
void calibration_solve_ticking(calibration_t *calibration, calibration_result_t *result,
                               calibration_tick_t tick, void *context);
/* The nominal configuration with a result's parameters in place. */
void calibration_apply(const calibration_parameters_t *parameters, estimator_config_t *config);
/* A reason bit's explanation, for a person. */
const char *calibration_reason_text(uint32_t reason);

#endif
