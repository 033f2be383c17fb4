#include "estimator_types.h"

#include <math.h>
#include <stddef.h>

#define DEG_TO_RAD 0.01745329251994329577f
#define STANDARD_GRAVITY 9.81f

void estimator_config_default(estimator_config_t *config)
{
    *config = (estimator_config_t){
        .upper_arm_m = 0.30f,
        .forearm_m = 0.27f,
        .accel_a_m = 0.10f,
        .accel_b_m = 0.22f,
        .gravity_mps2 = STANDARD_GRAVITY,
        .handle_offset = QUAT_IDENTITY,

        .rate_time_constant_s = 0.5f,
        .rate_sigma_radps = 1.5f,
        .bias_walk_radps_rthz = 1e-5f,
        .quat_walk_rthz = 1e-6f,
        .gyro_sigma_radps = 7e-3f,
        .attitude_noise_from_fit = true,
        .attitude_sigma = 1e-3f,
        .initial_rate_var = 1.0f,
        .initial_bias_var = 0.03f * 0.03f,
        .initial_quat_var = 1e-4f,

        .gn_iterations = 1,
        .gn_initial_iterations = 30,
        .gn_step_tolerance = 1e-6f,
        .gn_damping = 1e-6f,
        /* The real noise, since the fit's covariance feeds the filter: 110 ug/rtHz white to
         * 500 Hz after the filter inversion, x averaged over two chips, eq 5's gain of 2.0;
         * the robot's 0.1 mm wrist noise, doubled for the elbow angle it also sets. */
        .gn_gravity_sigma_mps2 = 0.045f,
        .gn_wrist_sigma_m = 2e-4f,

        .gate_enabled = true,
        .accel_range_mps2 = 1.7f * STANDARD_GRAVITY,
        .gyro_range_radps = 150.0f * DEG_TO_RAD,
        .saturation_fraction = 0.97f,
        .gravity_gate_mps2 = 1.0f,
        .gate_holdoff_s = 0.05f,

        .accel_filter_hz = 50.0f,
        .gyro_filter_hz = 40.0f,

        .max_accel_mps2 = 20.0f * STANDARD_GRAVITY,
        .max_rate_radps = 20.0f,
        .hand_norm_tolerance = 0.05f,
        .min_wrist_distance_m = 0.01f,
        .max_gap_s = 0.1f,

        .settle_time_s = 1.0f,
        .gimbal_flag_rad = 1.0f * DEG_TO_RAD,
    };
}

static bool all_finite(const float *values, size_t count)
{
    for (size_t i = 0; i < count; i++) {
        if (!isfinite(values[i])) {
            return false;
        }
    }
    return true;
}

estimator_error_t estimator_config_validate(const estimator_config_t *c)
{
    if (c == NULL) {
        return ESTIMATOR_ERROR_NULL;
    }
    const float values[] = {
        c->upper_arm_m, c->forearm_m, c->accel_a_m, c->accel_b_m, c->gravity_mps2,
        c->handle_offset.w, c->handle_offset.x, c->handle_offset.y, c->handle_offset.z,
        c->rate_time_constant_s, c->rate_sigma_radps, c->bias_walk_radps_rthz,
        c->quat_walk_rthz, c->gyro_sigma_radps, c->attitude_sigma, c->initial_rate_var,
        c->initial_bias_var, c->initial_quat_var, c->gn_step_tolerance, c->gn_damping,
        c->gn_gravity_sigma_mps2, c->gn_wrist_sigma_m, c->accel_range_mps2,
        c->gyro_range_radps, c->saturation_fraction, c->gravity_gate_mps2, c->gate_holdoff_s,
        c->accel_filter_hz, c->gyro_filter_hz, c->max_accel_mps2, c->max_rate_radps,
        c->hand_norm_tolerance, c->min_wrist_distance_m, c->max_gap_s, c->settle_time_s,
        c->gimbal_flag_rad,
    };
    if (!all_finite(values, sizeof values / sizeof values[0])) {
        return ESTIMATOR_ERROR_NOT_FINITE;
    }
    if (!(c->upper_arm_m > 0.0f) || !(c->forearm_m > 0.0f) || !(c->gravity_mps2 > 0.0f) ||
        !(c->accel_a_m >= 0.0f) || !(c->accel_a_m <= c->upper_arm_m) ||
        !(c->accel_b_m >= 0.0f) || !(c->accel_b_m <= c->upper_arm_m) ||
        !(fabsf(c->accel_b_m - c->accel_a_m) >= 1e-3f) ||
        !(fabsf(quat_norm(c->handle_offset) - 1.0f) <= 1e-3f)) {
        return ESTIMATOR_ERROR_GEOMETRY;
    }
    if (!(c->rate_time_constant_s > 0.0f) || !(c->rate_sigma_radps > 0.0f) ||
        !(c->bias_walk_radps_rthz >= 0.0f) || !(c->quat_walk_rthz >= 0.0f) ||
        !(c->gyro_sigma_radps > 0.0f) || !(c->attitude_sigma > 0.0f) ||
        !(c->initial_rate_var > 0.0f) || !(c->initial_bias_var > 0.0f) ||
        !(c->initial_quat_var > 0.0f) || c->gn_iterations < 1 || c->gn_iterations > 100 ||
        c->gn_initial_iterations < 1 || c->gn_initial_iterations > 1000 ||
        !(c->gn_step_tolerance >= 0.0f) || !(c->gn_damping >= 0.0f) ||
        !(c->gn_damping < 1.0f) || !(c->gn_gravity_sigma_mps2 > 0.0f) ||
        !(c->gn_wrist_sigma_m > 0.0f)) {
        return ESTIMATOR_ERROR_TUNING;
    }
    if (!(c->accel_range_mps2 > 0.0f) || !(c->gyro_range_radps > 0.0f) ||
        !(c->saturation_fraction > 0.0f) || !(c->saturation_fraction <= 1.0f) ||
        !(c->gravity_gate_mps2 > 0.0f) || !(c->gate_holdoff_s >= 0.0f)) {
        return ESTIMATOR_ERROR_GATE;
    }
    if (!(c->accel_filter_hz >= 0.0f) || !(c->gyro_filter_hz >= 0.0f)) {
        return ESTIMATOR_ERROR_FILTER;
    }
    if (!(c->max_accel_mps2 > 0.0f) || !(c->max_rate_radps > 0.0f) ||
        !(c->hand_norm_tolerance > 0.0f) || !(c->hand_norm_tolerance < 1.0f) ||
        !(c->min_wrist_distance_m >= 0.0f) || !(c->max_gap_s > 0.0f) ||
        !(c->settle_time_s >= 0.0f) || !(c->gimbal_flag_rad >= 0.0f) ||
        !(c->gimbal_flag_rad < 1.5f)) {
        return ESTIMATOR_ERROR_LIMITS;
    }
    return ESTIMATOR_OK;
}

const char *estimator_error_string(estimator_error_t error)
{
    switch (error) {
    case ESTIMATOR_OK:
        return "ok";
    case ESTIMATOR_ERROR_NULL:
        return "null argument";
    case ESTIMATOR_ERROR_NOT_FINITE:
        return "a configuration value is not finite";
    case ESTIMATOR_ERROR_GEOMETRY:
        return "invalid geometry: lengths must be positive, accelerometer distances within the "
               "upper arm and apart, the handle offset a unit quaternion (the fixed-point build "
               "also needs lengths below 4 m and the accelerometers at least 1/16 of the farther "
               "one's distance apart)";
    case ESTIMATOR_ERROR_TUNING:
        return "invalid filter or Gauss-Newton tuning: noise terms must be positive";
    case ESTIMATOR_ERROR_GATE:
        return "invalid saturation gate: ranges and threshold must be positive (the fixed-point "
               "build also needs the hold-off below 2 s and the threshold below 64 m/s^2)";
    case ESTIMATOR_ERROR_FILTER:
        return "invalid sensor filter corner: must be >= 0 (0 disables)";
    case ESTIMATOR_ERROR_LIMITS:
        return "invalid input limits (the fixed-point build needs max_gap_s below 2 s, "
               "max_accel_mps2 below 256, max_rate_radps below 32)";
    }
    return "unknown error";
}
