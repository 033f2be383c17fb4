/* The board's persistent settings: what differs per patient and per board (arm geometry,
 * calibration, output rates, pose timeouts). Everything else in the estimator's and the
 * front end's configuration is a property of the sensors and the method and comes from
 * their defaults.
 *
 * Every field is 4 bytes (float or uint32_t), so the struct has no padding, any stored bit
 * pattern reads back as some value, and app_settings_validate catches the ones that are
 * not settings (NaN, a zero scale, a rate that does not divide the frame rate...). */
#ifndef ARMPOSE_APP_SETTINGS_H
#define ARMPOSE_APP_SETTINGS_H

#include <stdint.h>

#include "armpose/check_result.h"
#include "armpose/estimator.h"
#include "armpose/sensor_frontend.h"

#define APP_FRAME_RATE_HZ 1000u
#define APP_FRAME_PERIOD_US (1000000u / APP_FRAME_RATE_HZ)
#define APP_MAX_STATUS_RATE_HZ 100u
#define APP_MAX_POSE_STALE_MS 1000u
#define APP_MAX_POSE_FAULT_MS 60000u

typedef struct {
    float upper_arm_m;
    float forearm_m;
    /* The accelerometer points in the upper-arm frame (estimator_config_t's accel_*_m): a
     * calibration finds them off the axis too. */
    vec3_t accel_a_m;
    vec3_t accel_b_m;
    vec3_t shoulder_m; /* shoulder centre, robot base frame */
    quat_t mount;      /* board frame to upper-arm frame */
    quat_t handle_offset;
    sensor_accel_calibration_t accel_a;
    sensor_accel_calibration_t accel_b;
    sensor_gyro_calibration_t gyro;
    uint32_t posture_rate_hz; /* divides APP_FRAME_RATE_HZ; with the status rate within
                                   * the CAN bus budget (can_bus_budget.h) */
    uint32_t status_rate_hz;  /* divides APP_FRAME_RATE_HZ, <= APP_MAX_STATUS_RATE_HZ */
    uint32_t pose_stale_ms;   /* an older robot pose: gyro-only */
    uint32_t pose_fault_ms;   /* an older robot pose: fault, restart when poses return */
} app_settings_t;

/* The settings a configuration request can read and write one at a time. The numbers are
 * the ConfigRequest ParameterId values of the CAN protocol. ACCEL_A_M and ACCEL_B_M are the
 * older distances down the humeral axis: a write puts the point on the axis, (0, 0, -d);
 * a read gives -z of the position, whatever its x and y. */
typedef enum {
    APP_PARAMETER_UPPER_ARM_M = 1,
    APP_PARAMETER_FOREARM_M = 2,
    APP_PARAMETER_ACCEL_A_M = 3,
    APP_PARAMETER_ACCEL_B_M = 4,
    APP_PARAMETER_POSTURE_RATE_HZ = 5,
    APP_PARAMETER_STATUS_RATE_HZ = 6,
    APP_PARAMETER_POSE_STALE_MS = 7,
    APP_PARAMETER_POSE_FAULT_MS = 8,
    APP_PARAMETER_SHOULDER_X_M = 9,
    APP_PARAMETER_SHOULDER_Y_M = 10,
    APP_PARAMETER_SHOULDER_Z_M = 11,
    /* The mount's vector part with the scalar part q0 = sqrt(1 - |v|^2) >= 0 implied, as the
     * protocol sends quaternions: every value a write leaves is a rotation, so the three
     * components can be written one at a time (a component that would make |v| > 1 is
     * refused). Reads give the sign with q0 >= 0. */
    APP_PARAMETER_MOUNT_Q1 = 12,
    APP_PARAMETER_MOUNT_Q2 = 13,
    APP_PARAMETER_MOUNT_Q3 = 14,
    APP_PARAMETER_ACCEL_A_X_M = 15,
    APP_PARAMETER_ACCEL_A_Y_M = 16,
    APP_PARAMETER_ACCEL_A_Z_M = 17,
    APP_PARAMETER_ACCEL_B_X_M = 18,
    APP_PARAMETER_ACCEL_B_Y_M = 19,
    APP_PARAMETER_ACCEL_B_Z_M = 20
} app_parameter_t;

typedef enum {
    APP_SETTINGS_OK = 0,
    APP_SETTINGS_ERROR_NULL,
    APP_SETTINGS_ERROR_GEOMETRY,    /* the estimator refuses it */
    APP_SETTINGS_ERROR_CALIBRATION, /* the front end refuses it */
    APP_SETTINGS_ERROR_RATE,
    APP_SETTINGS_ERROR_TIMEOUT,
    APP_SETTINGS_ERROR_UNKNOWN_PARAMETER,
    APP_SETTINGS_ERROR_NOT_INTEGER /* a rate or timeout parameter given a fraction */
} app_settings_error_t;

/* The reference board (docs/method.md) and its default rates: posture 100 Hz, status
 * 10 Hz, pose stale after 20 ms, fault after 500 ms. */
void app_settings_default(app_settings_t *settings);
ARMPOSE_CHECK_RESULT
app_settings_error_t app_settings_validate(const app_settings_t *settings);
const char *app_settings_error_string(app_settings_error_t error);

/* The full configurations the settings select: the defaults with the settings laid over.
 * Either output may be NULL. */
void app_settings_apply(const app_settings_t *settings, estimator_config_t *estimator,
                        sensor_frontend_config_t *frontend);
/* The geometry a calibration fits (calibration_apply's fields) from an estimator
 * configuration into the settings; the rest of *settings is kept. Not validated. */
void app_settings_take_geometry(app_settings_t *settings, const estimator_config_t *estimator);

/* One parameter as a float. */
ARMPOSE_CHECK_RESULT
app_settings_error_t app_settings_get(const app_settings_t *settings, uint32_t parameter,
                                      float *value);
/* Changes one parameter if the settings stay valid with it; otherwise *settings is left as
 * it was and the error says why. */
ARMPOSE_CHECK_RESULT
app_settings_error_t app_settings_set(app_settings_t *settings, uint32_t parameter, float value);

#endif
