#include "app_settings.h"

#include <math.h>
#include <stddef.h>

#include "can_bus_budget.h"
#include "armpose/estimator.h"

/* Every field 4 bytes, no padding: see app_settings.h. */
typedef char
    app_settings_all_words[(sizeof(app_settings_t) % 4u == 0u && sizeof(float) == 4u) ? 1 : -1];

void app_settings_default(app_settings_t *settings)
{
    estimator_config_t estimator;
    sensor_frontend_config_t frontend;
    estimator_config_default(&estimator);
    sensor_frontend_config_default(&frontend);
    *settings = (app_settings_t){
        .upper_arm_m = estimator.upper_arm_m,
        .forearm_m = estimator.forearm_m,
        .accel_a_m = estimator.accel_a_m,
        .accel_b_m = estimator.accel_b_m,
        .shoulder_m = estimator.shoulder_m,
        .mount = estimator.mount,
        .handle_offset = estimator.handle_offset,
        .accel_a = frontend.accel_a,
        .accel_b = frontend.accel_b,
        .gyro = frontend.gyro,
        .posture_rate_hz = 100u,
        .status_rate_hz = 10u,
        .pose_stale_ms = 20u,
        .pose_fault_ms = 500u,
    };
}

void app_settings_apply(const app_settings_t *settings, estimator_config_t *estimator,
                        sensor_frontend_config_t *frontend)
{
    if (estimator != NULL) {
        estimator_config_default(estimator);
        estimator->upper_arm_m = settings->upper_arm_m;
        estimator->forearm_m = settings->forearm_m;
        estimator->accel_a_m = settings->accel_a_m;
        estimator->accel_b_m = settings->accel_b_m;
        estimator->shoulder_m = settings->shoulder_m;
        estimator->mount = settings->mount;
        estimator->handle_offset = settings->handle_offset;
    }
    if (frontend != NULL) {
        sensor_frontend_config_default(frontend);
        frontend->accel_a = settings->accel_a;
        frontend->accel_b = settings->accel_b;
        frontend->gyro = settings->gyro;
    }
}

void app_settings_take_geometry(app_settings_t *settings, const estimator_config_t *estimator)
{
    settings->upper_arm_m = estimator->upper_arm_m;
    settings->forearm_m = estimator->forearm_m;
    settings->accel_a_m = estimator->accel_a_m;
    settings->accel_b_m = estimator->accel_b_m;
    settings->shoulder_m = estimator->shoulder_m;
    settings->mount = estimator->mount;
}

static int divides_frame_rate(uint32_t rate_hz)
{
    return rate_hz > 0u && APP_FRAME_RATE_HZ % rate_hz == 0u;
}

app_settings_error_t app_settings_validate(const app_settings_t *settings)
{
    if (settings == NULL) {
        return APP_SETTINGS_ERROR_NULL;
    }
    estimator_config_t estimator;
    sensor_frontend_config_t frontend;
    app_settings_apply(settings, &estimator, &frontend);
    /* The build's own rules: the fixed-point one refuses more, and settings it would accept
     * here only to fail at the estimator's start would be stored and reported as good. */
    if (estimator_validate(&estimator, NULL) != ESTIMATOR_OK) {
        return APP_SETTINGS_ERROR_GEOMETRY;
    }
    if (sensor_frontend_config_validate(&frontend) != SENSOR_FRONTEND_OK) {
        return APP_SETTINGS_ERROR_CALIBRATION;
    }
    if (!divides_frame_rate(settings->posture_rate_hz) ||
        !divides_frame_rate(settings->status_rate_hz) ||
        settings->status_rate_hz > APP_MAX_STATUS_RATE_HZ ||
        CAN_BUS_LOAD_BITS_PER_S(settings->posture_rate_hz, settings->status_rate_hz) >
            CAN_BUS_BUDGET_BITS_PER_S) {
        return APP_SETTINGS_ERROR_RATE;
    }
    if (settings->pose_stale_ms < 1u || settings->pose_stale_ms > APP_MAX_POSE_STALE_MS ||
        settings->pose_fault_ms <= settings->pose_stale_ms ||
        settings->pose_fault_ms > APP_MAX_POSE_FAULT_MS) {
        return APP_SETTINGS_ERROR_TIMEOUT;
    }
    return APP_SETTINGS_OK;
}

const char *app_settings_error_string(app_settings_error_t error)
{
    switch (error) {
        case APP_SETTINGS_OK:
            return "ok";
        case APP_SETTINGS_ERROR_NULL:
            return "null settings";
        case APP_SETTINGS_ERROR_GEOMETRY:
            return "arm geometry refused by the estimator";
        case APP_SETTINGS_ERROR_CALIBRATION:
            return "calibration refused by the sensor front end";
        case APP_SETTINGS_ERROR_RATE:
            return "output rate does not divide the frame rate or exceeds its bound";
        case APP_SETTINGS_ERROR_TIMEOUT:
            return "pose timeouts out of range (need 1 <= stale < fault)";
        case APP_SETTINGS_ERROR_UNKNOWN_PARAMETER:
            return "unknown parameter";
        case APP_SETTINGS_ERROR_NOT_INTEGER:
            return "parameter needs a whole number";
    }
    return "unknown error";
}

static float *float_field(app_settings_t *settings, uint32_t parameter)
{
    switch (parameter) {
        case APP_PARAMETER_UPPER_ARM_M:
            return &settings->upper_arm_m;
        case APP_PARAMETER_FOREARM_M:
            return &settings->forearm_m;
        case APP_PARAMETER_SHOULDER_X_M:
            return &settings->shoulder_m.x;
        case APP_PARAMETER_SHOULDER_Y_M:
            return &settings->shoulder_m.y;
        case APP_PARAMETER_SHOULDER_Z_M:
            return &settings->shoulder_m.z;
        case APP_PARAMETER_ACCEL_A_X_M:
            return &settings->accel_a_m.x;
        case APP_PARAMETER_ACCEL_A_Y_M:
            return &settings->accel_a_m.y;
        case APP_PARAMETER_ACCEL_A_Z_M:
            return &settings->accel_a_m.z;
        case APP_PARAMETER_ACCEL_B_X_M:
            return &settings->accel_b_m.x;
        case APP_PARAMETER_ACCEL_B_Y_M:
            return &settings->accel_b_m.y;
        case APP_PARAMETER_ACCEL_B_Z_M:
            return &settings->accel_b_m.z;
        default:
            return NULL;
    }
}

/* The older distance parameters: a point d down the axis is (0, 0, -d). */
static vec3_t *distance_field(app_settings_t *settings, uint32_t parameter)
{
    switch (parameter) {
        case APP_PARAMETER_ACCEL_A_M:
            return &settings->accel_a_m;
        case APP_PARAMETER_ACCEL_B_M:
            return &settings->accel_b_m;
        default:
            return NULL;
    }
}

/* The mount's vector part of the sign that makes q0 >= 0; index 0..2 for q1..q3, or -1. */
static int mount_component(uint32_t parameter)
{
    switch (parameter) {
        case APP_PARAMETER_MOUNT_Q1:
            return 0;
        case APP_PARAMETER_MOUNT_Q2:
            return 1;
        case APP_PARAMETER_MOUNT_Q3:
            return 2;
        default:
            return -1;
    }
}

static void mount_vector(quat_t q, float v[3])
{
    float sign = q.w < 0.0f ? -1.0f : 1.0f;
    v[0] = sign * q.x;
    v[1] = sign * q.y;
    v[2] = sign * q.z;
}

static uint32_t *integer_field(app_settings_t *settings, uint32_t parameter)
{
    switch (parameter) {
        case APP_PARAMETER_POSTURE_RATE_HZ:
            return &settings->posture_rate_hz;
        case APP_PARAMETER_STATUS_RATE_HZ:
            return &settings->status_rate_hz;
        case APP_PARAMETER_POSE_STALE_MS:
            return &settings->pose_stale_ms;
        case APP_PARAMETER_POSE_FAULT_MS:
            return &settings->pose_fault_ms;
        default:
            return NULL;
    }
}

app_settings_error_t app_settings_get(const app_settings_t *settings, uint32_t parameter,
                                      float *value)
{
    if (settings == NULL || value == NULL) {
        return APP_SETTINGS_ERROR_NULL;
    }
    app_settings_t fields = *settings; /* the lookups hand out pointers into a struct */
    const float *real = float_field(&fields, parameter);
    const uint32_t *integer = integer_field(&fields, parameter);
    const vec3_t *distance = distance_field(&fields, parameter);
    int component = mount_component(parameter);
    if (real != NULL) {
        *value = *real;
    } else if (distance != NULL) {
        *value = -distance->z;
    } else if (component >= 0) {
        float v[3];
        mount_vector(fields.mount, v);
        *value = v[component];
    } else if (integer != NULL) {
        *value = (float)*integer;
    } else {
        return APP_SETTINGS_ERROR_UNKNOWN_PARAMETER;
    }
    return APP_SETTINGS_OK;
}

app_settings_error_t app_settings_set(app_settings_t *settings, uint32_t parameter, float value)
{
    if (settings == NULL) {
        return APP_SETTINGS_ERROR_NULL;
    }
    app_settings_t candidate = *settings;
    float *real = float_field(&candidate, parameter);
    uint32_t *integer = integer_field(&candidate, parameter);
    vec3_t *distance = distance_field(&candidate, parameter);
    int component = mount_component(parameter);
    if (real != NULL) {
        *real = value;
    } else if (distance != NULL) {
        *distance = (vec3_t){0.0f, 0.0f, -value};
    } else if (component >= 0) {
        float v[3];
        mount_vector(candidate.mount, v);
        v[component] = value;
        float vector_norm2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        /* False for NaN too. */
        if (!(vector_norm2 <= 1.0f)) {
            return APP_SETTINGS_ERROR_GEOMETRY;
        }
        candidate.mount = (quat_t){sqrtf(1.0f - vector_norm2), v[0], v[1], v[2]};
    } else if (integer != NULL) {
        /* 2^24: every integer below is exact in float, and far above any bound. */
        if (!(value >= 0.0f && value <= 16777216.0f) || floorf(value) != value) {
            return APP_SETTINGS_ERROR_NOT_INTEGER;
        }
        *integer = (uint32_t)value;
    } else {
        return APP_SETTINGS_ERROR_UNKNOWN_PARAMETER;
    }
    app_settings_error_t error = app_settings_validate(&candidate);
    if (error == APP_SETTINGS_OK) {
        *settings = candidate;
    }
    return error;
}
