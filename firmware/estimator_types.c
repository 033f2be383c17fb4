#include "armpose/estimator_types.h"

#include <math.h>
#include <stddef.h>

#define DEG_TO_RAD 0.01745329251994329577f
#define STANDARD_GRAVITY 9.81f

void estimator_config_default(estimator_config_t *config)
{
    *config = (estimator_config_t){
        .upper_arm_m = 0.30f,
        .forearm_m = 0.27f,
        .accel_a_m = {0.0f, 0.0f, -0.10f},
        .accel_b_m = {0.0f, 0.0f, -0.22f},
        .gravity_mps2 = STANDARD_GRAVITY,
        .handle_offset = QUAT_IDENTITY,
        .shoulder_m = {0.0f, 0.0f, 0.0f},
        .mount = QUAT_IDENTITY,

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
        .angular_accel_bandwidth_hz = 50.0f,

        .max_accel_mps2 = 20.0f * STANDARD_GRAVITY,
        .max_rate_radps = 20.0f,
        .hand_norm_tolerance = 0.05f,
        .min_wrist_distance_m = 0.01f,
        .wrist_reach_margin_m = 0.05f,
        .max_wrist_speed_mps = 10.0f,
        .max_gap_s = 0.1f,

        .settle_time_s = 1.0f,
        /* Measured on simulated sessions: correct ones of every scenario stay below 2 (the
         * wall's impacts clipped), a 5 deg slip of the board within a second reaches 24-30
         * and crosses 10 within 0.5-0.8 s of its start. */
        .mismatch_cost_threshold = 10.0f,
        .mismatch_time_constant_s = 0.3f,
        .gimbal_flag_rad = 1.0f * DEG_TO_RAD,
    };
}

/* Records the first broken rule; true when the rule holds. */
static bool rule(bool holds, estimator_error_t error, const char *field, const char *text,
                 estimator_config_fault_t *fault)
{
    if (!holds && fault->error == ESTIMATOR_OK) {
        *fault = (estimator_config_fault_t){.error = error, .field = field, .rule = text};
    }
    return holds;
}

#define FINITE_FIELD(member) \
    {                        \
#member, &c->member  \
    }

static void check_finite(const estimator_config_t *c, estimator_config_fault_t *fault)
{
    const struct {
        const char *name;
        const float *value;
    } fields[] = {
        FINITE_FIELD(upper_arm_m),
        FINITE_FIELD(forearm_m),
        FINITE_FIELD(accel_a_m.x),
        FINITE_FIELD(accel_a_m.y),
        FINITE_FIELD(accel_a_m.z),
        FINITE_FIELD(accel_b_m.x),
        FINITE_FIELD(accel_b_m.y),
        FINITE_FIELD(accel_b_m.z),
        FINITE_FIELD(gravity_mps2),
        FINITE_FIELD(handle_offset.w),
        FINITE_FIELD(handle_offset.x),
        FINITE_FIELD(handle_offset.y),
        FINITE_FIELD(handle_offset.z),
        FINITE_FIELD(shoulder_m.x),
        FINITE_FIELD(shoulder_m.y),
        FINITE_FIELD(shoulder_m.z),
        FINITE_FIELD(mount.w),
        FINITE_FIELD(mount.x),
        FINITE_FIELD(mount.y),
        FINITE_FIELD(mount.z),
        FINITE_FIELD(rate_time_constant_s),
        FINITE_FIELD(rate_sigma_radps),
        FINITE_FIELD(bias_walk_radps_rthz),
        FINITE_FIELD(quat_walk_rthz),
        FINITE_FIELD(gyro_sigma_radps),
        FINITE_FIELD(attitude_sigma),
        FINITE_FIELD(initial_rate_var),
        FINITE_FIELD(initial_bias_var),
        FINITE_FIELD(initial_quat_var),
        FINITE_FIELD(gn_step_tolerance),
        FINITE_FIELD(gn_damping),
        FINITE_FIELD(gn_gravity_sigma_mps2),
        FINITE_FIELD(gn_wrist_sigma_m),
        FINITE_FIELD(accel_range_mps2),
        FINITE_FIELD(gyro_range_radps),
        FINITE_FIELD(saturation_fraction),
        FINITE_FIELD(gravity_gate_mps2),
        FINITE_FIELD(gate_holdoff_s),
        FINITE_FIELD(accel_filter_hz),
        FINITE_FIELD(gyro_filter_hz),
        FINITE_FIELD(angular_accel_bandwidth_hz),
        FINITE_FIELD(max_accel_mps2),
        FINITE_FIELD(max_rate_radps),
        FINITE_FIELD(hand_norm_tolerance),
        FINITE_FIELD(min_wrist_distance_m),
        FINITE_FIELD(wrist_reach_margin_m),
        FINITE_FIELD(max_wrist_speed_mps),
        FINITE_FIELD(max_gap_s),
        FINITE_FIELD(settle_time_s),
        FINITE_FIELD(gimbal_flag_rad),
        FINITE_FIELD(mismatch_cost_threshold),
        FINITE_FIELD(mismatch_time_constant_s),
    };
    for (size_t i = 0; i < sizeof fields / sizeof fields[0]; i++) {
        if (!rule(isfinite(*fields[i].value), ESTIMATOR_ERROR_NOT_FINITE, fields[i].name,
                  "must be finite", fault)) {
            return;
        }
    }
}

static bool within(float value, float low, float high)
{
    return value >= low && value <= high;
}

static float radial_offset(vec3_t p)
{
    return sqrtf(p.x * p.x + p.y * p.y);
}

static void check_geometry(const estimator_config_t *c, estimator_config_fault_t *fault)
{
    const estimator_error_t e = ESTIMATOR_ERROR_GEOMETRY;
    /* Human segments, with room for a child and a tall adult: a length outside this is a
     * typing or unit error, not a patient. */
    (void)(rule(within(c->upper_arm_m, ESTIMATOR_MIN_SEGMENT_M, ESTIMATOR_MAX_SEGMENT_M), e,
                "upper_arm_m", "must be within [0.1, 0.6] m", fault) &&
           rule(within(c->forearm_m, ESTIMATOR_MIN_SEGMENT_M, ESTIMATOR_MAX_SEGMENT_M), e,
                "forearm_m", "must be within [0.1, 0.6] m", fault) &&
           rule(within(-c->accel_a_m.z, 0.0f, c->upper_arm_m), e, "accel_a_m",
                "must lie between the shoulder and the elbow (z within [-upper_arm_m, 0])",
                fault) &&
           rule(within(-c->accel_b_m.z, 0.0f, c->upper_arm_m), e, "accel_b_m",
                "must lie between the shoulder and the elbow (z within [-upper_arm_m, 0])",
                fault) &&
           rule(radial_offset(c->accel_a_m) <= ESTIMATOR_MAX_RADIAL_OFFSET_M, e, "accel_a_m",
                "must be within 0.15 m of the humeral axis", fault) &&
           rule(radial_offset(c->accel_b_m) <= ESTIMATOR_MAX_RADIAL_OFFSET_M, e, "accel_b_m",
                "must be within 0.15 m of the humeral axis", fault) &&
           rule(fabsf(c->accel_b_m.z - c->accel_a_m.z) >= 1e-3f, e, "accel_b_m",
                "must be at least 1 mm from accel_a_m along the humeral axis", fault) &&
           rule(within(c->gravity_mps2, 9.7f, 9.9f), e, "gravity_mps2",
                "must be within [9.7, 9.9] m/s^2 (the Earth's)", fault) &&
           rule(fabsf(quat_norm(c->handle_offset) - 1.0f) <= 1e-3f, e, "handle_offset",
                "must be a unit quaternion (norm within 1e-3 of 1)", fault) &&
           /* A patient sits at the robot, not across the room. */
           rule(vec3_norm(c->shoulder_m) <= ESTIMATOR_MAX_SHOULDER_M, e, "shoulder_m",
                "must be within 1 m of the robot's origin", fault) &&
           rule(fabsf(quat_norm(c->mount) - 1.0f) <= 1e-3f, e, "mount",
                "must be a unit quaternion (norm within 1e-3 of 1)", fault));
}

static void check_tuning(const estimator_config_t *c, estimator_config_fault_t *fault)
{
    const estimator_error_t e = ESTIMATOR_ERROR_TUNING;
    (void)(rule(c->rate_time_constant_s > 0.0f, e, "rate_time_constant_s", "must be > 0", fault) &&
           rule(c->rate_sigma_radps > 0.0f, e, "rate_sigma_radps", "must be > 0", fault) &&
           rule(c->bias_walk_radps_rthz >= 0.0f, e, "bias_walk_radps_rthz", "must be >= 0",
                fault) &&
           rule(c->quat_walk_rthz >= 0.0f, e, "quat_walk_rthz", "must be >= 0", fault) &&
           rule(c->gyro_sigma_radps > 0.0f, e, "gyro_sigma_radps", "must be > 0", fault) &&
           rule(c->attitude_sigma > 0.0f, e, "attitude_sigma", "must be > 0", fault) &&
           rule(c->initial_rate_var > 0.0f, e, "initial_rate_var", "must be > 0", fault) &&
           rule(c->initial_bias_var > 0.0f, e, "initial_bias_var", "must be > 0", fault) &&
           rule(c->initial_quat_var > 0.0f, e, "initial_quat_var", "must be > 0", fault) &&
           rule(c->gn_iterations >= 1 && c->gn_iterations <= 100, e, "gn_iterations",
                "must be within [1, 100]", fault) &&
           rule(c->gn_initial_iterations >= 1 && c->gn_initial_iterations <= 1000, e,
                "gn_initial_iterations", "must be within [1, 1000]", fault) &&
           rule(c->gn_step_tolerance >= 0.0f, e, "gn_step_tolerance", "must be >= 0", fault) &&
           rule(c->gn_damping >= 0.0f && c->gn_damping < 1.0f, e, "gn_damping",
                "must be within [0, 1)", fault) &&
           rule(c->gn_gravity_sigma_mps2 > 0.0f, e, "gn_gravity_sigma_mps2", "must be > 0",
                fault) &&
           rule(c->gn_wrist_sigma_m > 0.0f, e, "gn_wrist_sigma_m", "must be > 0", fault));
}

static void check_gate(const estimator_config_t *c, estimator_config_fault_t *fault)
{
    const estimator_error_t e = ESTIMATOR_ERROR_GATE;
    (void)(rule(c->accel_range_mps2 > 0.0f, e, "accel_range_mps2", "must be > 0", fault) &&
           rule(c->gyro_range_radps > 0.0f, e, "gyro_range_radps", "must be > 0", fault) &&
           rule(c->saturation_fraction > 0.0f && c->saturation_fraction <= 1.0f, e,
                "saturation_fraction", "must be within (0, 1]", fault) &&
           rule(c->gravity_gate_mps2 > 0.0f, e, "gravity_gate_mps2", "must be > 0", fault) &&
           rule(c->gate_holdoff_s >= 0.0f, e, "gate_holdoff_s", "must be >= 0", fault));
}

/* The inversion's gain 1 / (1 - exp(-2 pi f dt)) is largest at the lowest corner and the
 * shortest interval: 1 Hz and ESTIMATOR_MIN_DT_S give about 1.6e3, so float's rounding of
 * the difference costs at most ~1e-4 of a reading. Below that the gain runs away (1e-30 Hz:
 * infinite); above 10 kHz a first-order filter of a 1 kHz stream is no filter. */
static bool corner_usable(float corner_hz)
{
    return corner_hz == 0.0f || within(corner_hz, 1.0f, 1e4f);
}

static void check_filter(const estimator_config_t *c, estimator_config_fault_t *fault)
{
    const estimator_error_t e = ESTIMATOR_ERROR_FILTER;
    (void)(rule(corner_usable(c->accel_filter_hz), e, "accel_filter_hz",
                "must be 0 (no filter) or within [1, 10000] Hz", fault) &&
           rule(corner_usable(c->gyro_filter_hz), e, "gyro_filter_hz",
                "must be 0 (no filter) or within [1, 10000] Hz", fault));
}

static void check_limits(const estimator_config_t *c, estimator_config_fault_t *fault)
{
    const estimator_error_t e = ESTIMATOR_ERROR_LIMITS;
    (void)(rule(c->max_accel_mps2 > 0.0f, e, "max_accel_mps2", "must be > 0", fault) &&
           rule(c->max_rate_radps > 0.0f, e, "max_rate_radps", "must be > 0", fault) &&
           rule(c->hand_norm_tolerance > 0.0f && c->hand_norm_tolerance < 1.0f, e,
                "hand_norm_tolerance", "must be within (0, 1)", fault) &&
           rule(c->min_wrist_distance_m >= 0.0f, e, "min_wrist_distance_m", "must be >= 0",
                fault) &&
           rule(c->min_wrist_distance_m < c->upper_arm_m + c->forearm_m, e, "min_wrist_distance_m",
                "must be below upper_arm_m + forearm_m", fault) &&
           rule(within(c->wrist_reach_margin_m, 0.0f, 0.5f), e, "wrist_reach_margin_m",
                "must be within [0, 0.5] m", fault) &&
           rule(within(c->angular_accel_bandwidth_hz, 1.0f, 200.0f), e,
                "angular_accel_bandwidth_hz", "must be within [1, 200] Hz", fault) &&
           rule(within(c->max_wrist_speed_mps, 0.1f, 100.0f), e, "max_wrist_speed_mps",
                "must be within [0.1, 100] m/s", fault) &&
           rule(c->max_gap_s > ESTIMATOR_MIN_DT_S, e, "max_gap_s",
                "must be longer than the shortest sample interval, 1e-4 s", fault) &&
           rule(c->settle_time_s >= 0.0f, e, "settle_time_s", "must be >= 0", fault) &&
           rule(within(c->mismatch_cost_threshold, 1.0f, 1e4f), e, "mismatch_cost_threshold",
                "must be within [1, 10000]", fault) &&
           rule(within(c->mismatch_time_constant_s, 1e-3f, 10.0f), e, "mismatch_time_constant_s",
                "must be within [0.001, 10] s", fault) &&
           rule(c->gimbal_flag_rad >= 0.0f && c->gimbal_flag_rad < 1.5f, e, "gimbal_flag_rad",
                "must be within [0, 1.5) rad", fault));
}

estimator_error_t estimator_config_check(const estimator_config_t *c,
                                         estimator_config_fault_t *fault)
{
    estimator_config_fault_t local;
    estimator_config_fault_t *f = fault != NULL ? fault : &local;
    *f = (estimator_config_fault_t){.error = ESTIMATOR_OK, .field = NULL, .rule = NULL};
    if (c == NULL) {
        *f = (estimator_config_fault_t){
            .error = ESTIMATOR_ERROR_NULL, .field = NULL, .rule = "no configuration"};
        return f->error;
    }
    check_finite(c, f);
    if (f->error == ESTIMATOR_OK) {
        check_geometry(c, f);
        check_tuning(c, f);
        check_gate(c, f);
        check_filter(c, f);
        check_limits(c, f);
    }
    return f->error;
}

estimator_error_t estimator_config_validate(const estimator_config_t *c)
{
    return estimator_config_check(c, NULL);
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
            return "invalid geometry";
        case ESTIMATOR_ERROR_TUNING:
            return "invalid filter or Gauss-Newton tuning";
        case ESTIMATOR_ERROR_GATE:
            return "invalid saturation gate";
        case ESTIMATOR_ERROR_FILTER:
            return "invalid sensor filter corner";
        case ESTIMATOR_ERROR_LIMITS:
            return "invalid input limits";
    }
    return "unknown error";
}
