#include "armpose/fixed/fixed_estimator.h"

#include <math.h>
#include <stddef.h>

#include "armpose/fixed/fixed_math.h"

/* The stage hook of estimator.c, with the same meaning. */
#ifndef ESTIMATOR_PROFILE_STAGE
#define ESTIMATOR_PROFILE_STAGE(stage) ((void)0)
#endif

#define TWO_PI_F 6.28318530717958647692f
#define FX_TIME_MAX INT32_MAX
#define MISMATCH_FRAC 15
/* The fraction of alpha x p_r the compensation may miss, for the fit's weights: estimator.c's
 * LEVER_ALPHA_ERROR. */
#define LEVER_ALPHA_ERROR 0.5

/* ---------------------------------------------------------------------------------------
 * Configuration time: float in, Q formats out. */

static int32_t q_of(float value, int frac)
{
    return fx_from_double((double)value, frac);
}

static fx_scaled_t scaled_of(float value)
{
    return fx_scaled_from_double((double)value);
}

/* (value in frac bits)^2, for limits compared against squared norms. */
static uint64_t square_of(float value, int frac)
{
    uint64_t raw = (uint64_t)fx_from_double((double)fabsf(value), frac);
    return raw * raw;
}

static bool below(float value, float limit)
{
    return fabsf(value) < limit;
}

/* The lever p_r = w_A p_A + w_B p_B of two_point_gravity_init, in the board's axes as the
 * float build's lever_board_m (R(mount)^T p_r), in double: a configuration-time constant. */
static void lever_init(fx_estimator_t *e, const estimator_config_t *c)
{
    double span = (double)c->accel_a_m.z - (double)c->accel_b_m.z;
    double wa = -(double)c->accel_b_m.z / span, wb = (double)c->accel_a_m.z / span;
    double px = wa * (double)c->accel_a_m.x + wb * (double)c->accel_b_m.x;
    double py = wa * (double)c->accel_a_m.y + wb * (double)c->accel_b_m.y;
    double qw = (double)c->mount.w, qx = (double)c->mount.x, qy = (double)c->mount.y,
           qz = (double)c->mount.z;
    double n = sqrt(qw * qw + qx * qx + qy * qy + qz * qz);
    qw /= n;
    qx /= n;
    qy /= n;
    qz /= n;
    /* R^T p for p = (px, py, 0): the first two rows of R, read as columns. */
    double bx = (1.0 - 2.0 * (qy * qy + qz * qz)) * px + 2.0 * (qx * qy + qw * qz) * py;
    double by = 2.0 * (qx * qy - qw * qz) * px + (1.0 - 2.0 * (qx * qx + qz * qz)) * py;
    double bz = 2.0 * (qx * qz + qw * qy) * px + 2.0 * (qy * qz - qw * qx) * py;
    fx_lever_init(&e->lever, bx, by, bz);
    double sigma_per_alpha = LEVER_ALPHA_ERROR * sqrt(px * px + py * py);
    e->lever_error_sq = fx_scaled_from_double(sigma_per_alpha * sigma_per_alpha);
}

static void filter_inverse_init(fx_filter_inverse_t *filter, float corner_hz)
{
    filter->inverse_time_constant =
        corner_hz > 0.0f ? scaled_of(TWO_PI_F * corner_hz) : fx_scaled_from_int64(0, 0);
    filter->cached_dt = 0;
    filter->decay = 0;
    filter->gain = 1;
    filter->gain_frac = 0;
    filter->previous = (fx_vec3_t){0, 0, 0};
    filter->primed = false;
}

/* Limits of the Q formats that the common rules do not imply (their lengths and gravity
 * are well inside the formats already). */
static void check_formats(const estimator_config_t *c, estimator_config_fault_t *fault)
{
    const struct {
        bool holds;
        estimator_error_t error;
        const char *field;
        const char *rule;
    } rules[] = {
        {below(c->accel_b_m.z / (c->accel_b_m.z - c->accel_a_m.z), 16.0f), ESTIMATOR_ERROR_GEOMETRY,
         "accel_b_m",
         "must be at least 1/16 of the farther accelerometer's distance from accel_a_m "
         "(fixed point)"},
        {below(c->accel_a_m.z / (c->accel_b_m.z - c->accel_a_m.z), 16.0f), ESTIMATOR_ERROR_GEOMETRY,
         "accel_a_m",
         "must be at least 1/16 of the farther accelerometer's distance from accel_b_m "
         "(fixed point)"},
        {below(c->gate_holdoff_s, 2.0f), ESTIMATOR_ERROR_GATE, "gate_holdoff_s",
         "must be below 2 s (fixed point)"},
        {below(c->gravity_gate_mps2, 64.0f), ESTIMATOR_ERROR_GATE, "gravity_gate_mps2",
         "must be below 64 m/s^2 (fixed point)"},
        {below(c->max_gap_s, 2.0f), ESTIMATOR_ERROR_LIMITS, "max_gap_s",
         "must be below 2 s (fixed point)"},
        {below(c->max_accel_mps2, 256.0f), ESTIMATOR_ERROR_LIMITS, "max_accel_mps2",
         "must be below 256 m/s^2 (fixed point)"},
        {below(c->max_rate_radps, 32.0f), ESTIMATOR_ERROR_LIMITS, "max_rate_radps",
         "must be below 32 rad/s (fixed point)"},
        {below(c->min_wrist_distance_m, 8.0f), ESTIMATOR_ERROR_LIMITS, "min_wrist_distance_m",
         "must be below 8 m (fixed point)"},
        {below(c->settle_time_s, 1e6f), ESTIMATOR_ERROR_LIMITS, "settle_time_s",
         "must be below 1e6 s (fixed point)"},
    };
    for (size_t i = 0; i < sizeof rules / sizeof rules[0]; i++) {
        if (!rules[i].holds) {
            *fault = (estimator_config_fault_t){
                .error = rules[i].error, .field = rules[i].field, .rule = rules[i].rule};
            return;
        }
    }
}

estimator_error_t fx_estimator_config_check(const estimator_config_t *config,
                                            estimator_config_fault_t *fault)
{
    estimator_config_fault_t local;
    estimator_config_fault_t *f = fault != NULL ? fault : &local;
    if (estimator_config_check(config, f) == ESTIMATOR_OK) {
        check_formats(config, f);
    }
    return f->error;
}

estimator_error_t fx_estimator_init(fx_estimator_t *estimator, const estimator_config_t *config)
{
    if (estimator == NULL) {
        return ESTIMATOR_ERROR_NULL;
    }
    estimator->started = false;
    estimator_error_t error = fx_estimator_config_check(config, NULL);
    if (error != ESTIMATOR_OK) {
        return error;
    }
    const estimator_config_t *c = config;
    fx_arm_geometry_init(&estimator->arm, c->upper_arm_m, c->forearm_m);
    const attitude_solver_t solver = {
        .gravity_weight = 1.0f / c->gn_gravity_sigma_mps2,
        .wrist_weight = 1.0f / c->gn_wrist_sigma_m,
        .damping = c->gn_damping,
        .step_tolerance = c->gn_step_tolerance,
        .gravity_mps2 = c->gravity_mps2,
    };
    fx_attitude_solver_from_float(&estimator->solver, &solver);
    const ekf_process_noise_t noise = {
        .rate_time_constant_s = c->rate_time_constant_s,
        .rate_sigma_radps = c->rate_sigma_radps,
        .bias_walk_radps_rthz = c->bias_walk_radps_rthz,
        .quat_walk_rthz = c->quat_walk_rthz,
    };
    fx_ekf_process_noise_from_float(&estimator->process_noise, &noise);
    /* The distances along the axis, as the float build's two_point_gravity_init. */
    float distance_a = -c->accel_a_m.z, distance_b = -c->accel_b_m.z;
    float span = distance_b - distance_a;
    estimator->gravity_weight_a = q_of(distance_b / span, FX_LENGTH_FRAC);
    estimator->gravity_weight_b = q_of(-distance_a / span, FX_LENGTH_FRAC);
    lever_init(estimator, c);
    estimator->gravity_variance = scaled_of(c->gn_gravity_sigma_mps2 * c->gn_gravity_sigma_mps2);
    fx_angular_acceleration_init(&estimator->angular_acceleration, c->angular_accel_bandwidth_hz);
    /* | |g| - gravity | > gate as a band of |g|^2: no square root per sample. */
    float low = c->gravity_mps2 - c->gravity_gate_mps2,
          high = c->gravity_mps2 + c->gravity_gate_mps2;
    estimator->gravity_low_sq = low > 0.0f ? square_of(low, FX_ACCEL_FRAC) : 0;
    estimator->gravity_high_sq = square_of(high, FX_ACCEL_FRAC);
    estimator->handle_offset = fx_quat_normalise((fx_quat_t){
        q_of(c->handle_offset.w, FX_UNIT_FRAC), q_of(c->handle_offset.x, FX_UNIT_FRAC),
        q_of(c->handle_offset.y, FX_UNIT_FRAC), q_of(c->handle_offset.z, FX_UNIT_FRAC)});
    estimator->shoulder =
        (fx_vec3_t){q_of(c->shoulder_m.x, FX_LENGTH_FRAC), q_of(c->shoulder_m.y, FX_LENGTH_FRAC),
                    q_of(c->shoulder_m.z, FX_LENGTH_FRAC)};
    estimator->mount = fx_quat_normalise(
        (fx_quat_t){q_of(c->mount.w, FX_UNIT_FRAC), q_of(c->mount.x, FX_UNIT_FRAC),
                    q_of(c->mount.y, FX_UNIT_FRAC), q_of(c->mount.z, FX_UNIT_FRAC)});
    fx_quat_to_matrix(estimator->mount, estimator->mount_matrix);
    estimator->mount_is_identity = estimator->mount.w == FX_ONE_UNIT && estimator->mount.x == 0 &&
                                   estimator->mount.y == 0 && estimator->mount.z == 0;
    estimator->handle_offset_is_identity =
        estimator->handle_offset.w == FX_ONE_UNIT && estimator->handle_offset.x == 0 &&
        estimator->handle_offset.y == 0 && estimator->handle_offset.z == 0;
    estimator->gyro_variance = scaled_of(c->gyro_sigma_radps * c->gyro_sigma_radps);
    estimator->attitude_variance = scaled_of(c->attitude_sigma * c->attitude_sigma);
    estimator->initial_rate_var = scaled_of(c->initial_rate_var);
    estimator->initial_bias_var = scaled_of(c->initial_bias_var);
    estimator->initial_quat_var = scaled_of(c->initial_quat_var);
    estimator->max_accel_sq = square_of(c->max_accel_mps2, FX_ACCEL_FRAC);
    estimator->max_rate_sq = square_of(c->max_rate_radps, FX_RATE_FRAC);
    estimator->min_wrist_sq = square_of(c->min_wrist_distance_m, FX_LENGTH_FRAC);
    estimator->max_wrist_sq =
        square_of(c->upper_arm_m + c->forearm_m + c->wrist_reach_margin_m, FX_LENGTH_FRAC);
    estimator->max_wrist_speed = q_of(c->max_wrist_speed_mps, 16);
    estimator->wrist_slack = q_of(ESTIMATOR_WRIST_SLACK_M, FX_LENGTH_FRAC);
    estimator->min_dt = q_of(ESTIMATOR_MIN_DT_S, FX_TIME_FRAC);
    estimator->mismatch_threshold = q_of(c->mismatch_cost_threshold, MISMATCH_FRAC);
    estimator->mismatch_rate = q_of(1.0f / c->mismatch_time_constant_s, 16);
    /* |q|^2 in Q58 (each square shifted by 2 so that four of them cannot overflow). */
    float shortest = 1.0f - c->hand_norm_tolerance, longest = 1.0f + c->hand_norm_tolerance;
    estimator->hand_norm_sq_low = (uint64_t)fx_from_double((double)(shortest * shortest), 29) << 29;
    estimator->hand_norm_sq_high = (uint64_t)fx_from_double((double)(longest * longest), 29) << 29;
    estimator->max_gap = q_of(c->max_gap_s, FX_TIME_FRAC);
    estimator->accel_saturation = q_of(c->saturation_fraction * c->accel_range_mps2, FX_ACCEL_FRAC);
    estimator->gyro_saturation = q_of(c->saturation_fraction * c->gyro_range_radps, FX_RATE_FRAC);
    estimator->gate_holdoff = q_of(c->gate_holdoff_s, FX_TIME_FRAC);
    estimator->settle_time = (int64_t)((double)c->settle_time_s * 1073741824.0 + 0.5);
    estimator->gimbal_sine = q_of(sinf(c->gimbal_flag_rad), FX_UNIT_FRAC);
    estimator->gn_iterations = c->gn_iterations;
    estimator->gn_initial_iterations = c->gn_initial_iterations;
    estimator->gate_enabled = c->gate_enabled;
    estimator->attitude_noise_from_fit = c->attitude_noise_from_fit;
    filter_inverse_init(&estimator->accel_a_filter, c->accel_filter_hz);
    filter_inverse_init(&estimator->accel_b_filter, c->accel_filter_hz);
    filter_inverse_init(&estimator->gyro_filter, c->gyro_filter_hz);
    fx_estimator_reset(estimator);
    return ESTIMATOR_OK;
}

static void filter_inverse_reset(fx_filter_inverse_t *filter)
{
    filter->previous = (fx_vec3_t){0, 0, 0};
    filter->primed = false;
}

void fx_estimator_reset(fx_estimator_t *estimator)
{
    filter_inverse_reset(&estimator->accel_a_filter);
    filter_inverse_reset(&estimator->accel_b_filter);
    filter_inverse_reset(&estimator->gyro_filter);
    fx_angular_acceleration_reset(&estimator->angular_acceleration);
    const fx_quat_t identity = {FX_ONE_UNIT, 0, 0, 0};
    estimator->posture = (fx_posture_t){.qs = identity, .qe = identity, .qw = identity};
    supervision_reset(&estimator->supervision);
    estimator->pending_dt = 0;
    estimator->last_wrist = (fx_vec3_t){0, 0, 0};
    estimator->wrist_age = 0;
    estimator->gate_remaining = 0;
    estimator->time_since_start = 0;
    estimator->mismatch_level = 0;
    estimator->mismatch = false;
    estimator->started = false;
}

/* ---------------------------------------------------------------------------------------
 * The step. */

/* Time sums clamp at the format's end, ~2 s: beyond max_gap (< 2 s) the estimator restarts
 * anyway, so the clamp never changes a decision. Both operands are positive. */
static fx_time_t add_time(fx_time_t a, fx_time_t b)
{
    return a > FX_TIME_MAX - b ? FX_TIME_MAX : a + b;
}

static uint64_t square(int32_t v)
{
    int64_t s = (int64_t)v * v;
    return (uint64_t)s;
}

/* |v|^2 in twice v's fractional bits: < 3 * 2^62, no overflow in uint64. */
static uint64_t norm_sq(fx_vec3_t v)
{
    return square(v.x) + square(v.y) + square(v.z);
}

/* 1 / (sigma_g^2 + (LEVER_ALPHA_ERROR |alpha| |p_r|)^2), the float build's lever-weighted
 * gravity_weight squared. |alpha|^2 is Q32 within 3 * 2^62: a quarter of it fits int64. */
static fx_scaled_t lever_gravity_weight_sq(const fx_estimator_t *e, fx_vec3_t alpha)
{
    fx_scaled_t alpha_sq =
        fx_scaled_from_int64((int64_t)(norm_sq(alpha) >> 2), 2 - 2 * FX_ANGULAR_ACCEL_FRAC);
    fx_scaled_t variance =
        fx_scaled_add(e->gravity_variance, fx_scaled_mul(alpha_sq, e->lever_error_sq));
    fx_scaled_t weight = fx_rsqrt(variance);
    return fx_scaled_mul(weight, weight);
}

static uint64_t quat_norm_sq_q58(fx_quat_t q)
{
    return (square(q.w) >> 2) + (square(q.x) >> 2) + (square(q.y) >> 2) + (square(q.z) >> 2);
}

static bool magnitude_at_least(int32_t v, int32_t limit)
{
    int64_t m = v < 0 ? -(int64_t)v : (int64_t)v;
    return m >= limit;
}

static bool exceeds(fx_vec3_t v, int32_t limit)
{
    return magnitude_at_least(v.x, limit) || magnitude_at_least(v.y, limit) ||
           magnitude_at_least(v.z, limit);
}

/* A wrist that passed the reach check is within 1.7 m of the shoulder: two of them are
 * less than 2^29 apart in Q4.27, and the squared distance fits a uint64 with room. */
static bool wrist_move_possible(const fx_estimator_t *e, fx_vec3_t wrist, fx_time_t elapsed)
{
    int64_t dx = (int64_t)wrist.x - e->last_wrist.x;
    int64_t dy = (int64_t)wrist.y - e->last_wrist.y;
    int64_t dz = (int64_t)wrist.z - e->last_wrist.z;
    uint64_t moved_sq = (uint64_t)(dx * dx) + (uint64_t)(dy * dy) + (uint64_t)(dz * dz);
    /* Q16 * Q30 >> 19 = Q27; 4 m is beyond any move between two reachable wrists. */
    int64_t allowed = ((e->max_wrist_speed * elapsed) >> 19) + e->wrist_slack;
    if (allowed >= ((int64_t)4 << FX_LENGTH_FRAC)) {
        return true;
    }
    return moved_sq <= (uint64_t)(allowed * allowed);
}

/* dt: the time since the previous accepted sample, used once started. */
static bool sample_acceptable(const fx_estimator_t *e, const fx_estimator_sample_t *s,
                              fx_vec3_t wrist_from_shoulder, fx_time_t dt)
{
    if (s->sensor_flags & FX_ESTIMATOR_INPUT_UNREPRESENTABLE) {
        return false;
    }
    if (e->started && !(s->dt > 0 && dt >= e->min_dt)) {
        return false;
    }
    uint64_t wrist = norm_sq(wrist_from_shoulder);
    if (wrist < e->min_wrist_sq || wrist > e->max_wrist_sq) {
        return false;
    }
    if (e->started && dt <= e->max_gap &&
        !wrist_move_possible(e, wrist_from_shoulder, add_time(e->wrist_age, dt))) {
        return false;
    }
    uint64_t hand = quat_norm_sq_q58(s->hand);
    return norm_sq(s->accel_a) <= e->max_accel_sq && norm_sq(s->accel_b) <= e->max_accel_sq &&
           norm_sq(s->gyro) <= e->max_rate_sq && hand >= e->hand_norm_sq_low &&
           hand <= e->hand_norm_sq_high;
}

/* The discrete coefficients for a new sample period: exp and one 64-bit division, only when
 * dt changes. 1 - a below 2^-30 (dt < 1e-9 tau) leaves gain 0: no usable inversion, and
 * apply passes such samples through. */
static void filter_inverse_cache(fx_filter_inverse_t *filter, fx_time_t dt)
{
    filter->cached_dt = dt;
    fx_scaled_t x =
        fx_scaled_mul(fx_scaled_from_q(dt, FX_TIME_FRAC), filter->inverse_time_constant);
    /* exp(-x) is 0 in Q1.30 from x = 22.2 on (fx_exp_neg). From x = 32 on (x.e >= -24, the
     * mantissa being normalised) x is beyond Q5.26 as well: such a dt, at least 0.1 s at a
     * 50 Hz corner (a first dt, which is unchecked, or a long max_gap_s), gives the same 0
     * without converting, which would clamp. */
    filter->decay = x.m > 0 && x.e >= 5 - 29 ? 0 : fx_exp_neg(fx_scaled_to_q(x, FX_RATE_FRAC));
    int64_t one_minus = (int64_t)FX_ONE_UNIT - filter->decay;
    filter->gain = 0;
    filter->gain_frac = 0;
    if (one_minus <= 0) {
        return;
    }
    /* 1 / (1 - a) in Q32, then normalised to 30 significant bits. */
    uint64_t inverse = ((uint64_t)1 << 62) / (uint64_t)one_minus;
    int shift = 64 - fx_clz64(inverse) - 30;
    if (shift < 0) {
        shift = 0;
    }
    filter->gain = (int32_t)fx_round_shift((int64_t)inverse, shift);
    filter->gain_frac = 32 - shift;
}

/* x_k = (y_k - a y_{k-1}) / (1 - a) per component, in the measurement's own format. The
 * difference is kept with one extra bit: it saturates only beyond half the format's range
 * (128 m/s^2, 16 rad/s), where the input checks or the gate have already given up on it. */
static int32_t invert_component(const fx_filter_inverse_t *filter, int32_t y, int32_t previous)
{
    int64_t difference = (int64_t)y * FX_ONE_UNIT - (int64_t)filter->decay * previous;
    int64_t d = fx_saturate(fx_round_shift(difference, FX_UNIT_FRAC - 1));
    return fx_saturate(fx_round_shift(d * filter->gain, filter->gain_frac + 1));
}

static fx_vec3_t filter_inverse_apply(fx_filter_inverse_t *filter, fx_vec3_t measured, fx_time_t dt)
{
    if (filter->inverse_time_constant.m == 0) {
        return measured;
    }
    fx_vec3_t previous = filter->previous;
    bool primed = filter->primed;
    filter->previous = measured;
    filter->primed = true;
    if (!primed || !(dt > 0)) {
        return measured;
    }
    if (dt != filter->cached_dt) {
        filter_inverse_cache(filter, dt);
    }
    if (filter->gain == 0) {
        return measured;
    }
    return (fx_vec3_t){invert_component(filter, measured.x, previous.x),
                       invert_component(filter, measured.y, previous.y),
                       invert_component(filter, measured.z, previous.z)};
}

/* Eq 5: g = w_a f_A + w_b f_B, weights in Q4.27. */
static fx_vec3_t gravity_from_two_points(const fx_estimator_t *e, fx_vec3_t a, fx_vec3_t b)
{
    int64_t wa = e->gravity_weight_a, wb = e->gravity_weight_b;
    return (fx_vec3_t){
        fx_saturate(fx_round_shift(wa * a.x + wb * b.x, FX_LENGTH_FRAC)),
        fx_saturate(fx_round_shift(wa * a.y + wb * b.y, FX_LENGTH_FRAC)),
        fx_saturate(fx_round_shift(wa * a.z + wb * b.z, FX_LENGTH_FRAC)),
    };
}

static uint32_t publish(const fx_estimator_t *e, uint32_t flags, fx_estimator_output_t *output)
{
    const fx_posture_t *posture = &e->posture;
    output->qs = posture->qs;
    output->qe = posture->qe;
    output->qw = posture->qw;
    for (int i = 0; i < 7; i++) {
        output->theta[i] = posture->theta[i];
    }
    output->gyro_bias = e->started ? (fx_vec3_t){e->ekf.bias[0], e->ekf.bias[1], e->ekf.bias[2]}
                                   : (fx_vec3_t){0, 0, 0};
    output->flags = flags;
    return flags;
}

static uint32_t reject(fx_estimator_t *e, const fx_estimator_sample_t *sample,
                       fx_estimator_output_t *output)
{
    /* As the float build, the time of any rejected sample with a usable dt is carried (a
     * dt that did not convert is 0 here). */
    if (e->started && sample->dt > 0) {
        e->pending_dt = add_time(e->pending_dt, sample->dt);
    }
    return publish(e, supervision_rejected(&e->supervision, e->started), output);
}

/* As the float build's: the fit cost clipped at three times the threshold and low-passed,
 * with a hysteresis of half the threshold. Q16.15 holds costs to 65536 (saturated beyond,
 * then clipped; three times the largest threshold, 3e4, fits); the gain dt / tau, Q30, is
 * at most 1. */
/* The cost in Q16.15, clipped at clip: compared before it is converted, so that an impact's
 * cost of millions is clipped rather than saturated (a saturation the tests count as a
 * defect). A cost is never negative. */
static int32_t mismatch_sample(fx_scaled_t cost, int32_t clip)
{
    if (cost.m <= 0) {
        return 0;
    }
    int shift = cost.e + MISMATCH_FRAC;
    int64_t value;
    if (shift >= 32) {
        return clip;
    }
    value = shift >= 0 ? (int64_t)cost.m << shift : (shift <= -63 ? 0 : (int64_t)cost.m >> -shift);
    return value > clip ? clip : (int32_t)value;
}

static void update_mismatch(fx_estimator_t *e, fx_scaled_t cost, fx_time_t dt)
{
    int32_t sample = mismatch_sample(cost, 3 * e->mismatch_threshold);
    int64_t gain = (e->mismatch_rate * dt) >> 16;
    if (gain > ((int64_t)1 << 30)) {
        gain = (int64_t)1 << 30;
    }
    e->mismatch_level += (int32_t)(((int64_t)sample - e->mismatch_level) * gain >> 30);
    int32_t threshold = e->mismatch ? e->mismatch_threshold / 2 : e->mismatch_threshold;
    e->mismatch = e->mismatch_level > threshold;
}

/* Q_s from the board's attitude: Q_board * mount^-1 (the identity's product is exact, and
 * skipped). */
static fx_quat_t upper_arm_attitude(const fx_estimator_t *e, fx_quat_t board)
{
    return e->mount_is_identity ? board : fx_quat_multiply(board, fx_quat_conjugate(e->mount));
}

uint32_t fx_estimator_update(fx_estimator_t *e, const fx_estimator_sample_t *sample,
                             fx_estimator_output_t *output)
{
    fx_time_t dt = e->started ? add_time(sample->dt, e->pending_dt) : sample->dt;
    /* The robot reports the wrist in its own frame; the arm's geometry is about the
     * shoulder centre (a difference beyond the format saturates, and is out of reach). */
    const fx_vec3_t wrist = {fx_sub(sample->wrist.x, e->shoulder.x),
                             fx_sub(sample->wrist.y, e->shoulder.y),
                             fx_sub(sample->wrist.z, e->shoulder.z)};
    if (!sample_acceptable(e, sample, wrist, dt)) {
        return reject(e, sample, output);
    }
    uint32_t flags = supervision_front_end_flags(sample->sensor_flags);
    e->pending_dt = 0;
    if (e->started && dt > e->max_gap) {
        fx_estimator_reset(e);
        flags |= ESTIMATOR_FLAG_RESTARTED;
    }
    /* After the restart, which forgets the wrist (as the float build). */
    if (sample->sensor_flags & ESTIMATOR_INPUT_POSE_STALE) {
        e->wrist_age = add_time(e->wrist_age, dt > 0 ? dt : 0);
    } else {
        e->last_wrist = wrist;
        e->wrist_age = 0;
    }

    if (exceeds(sample->accel_a, e->accel_saturation) ||
        exceeds(sample->accel_b, e->accel_saturation)) {
        flags |= ESTIMATOR_FLAG_ACCEL_SATURATED;
    }
    const bool gyro_below_limit[3] = {!magnitude_at_least(sample->gyro.x, e->gyro_saturation),
                                      !magnitude_at_least(sample->gyro.y, e->gyro_saturation),
                                      !magnitude_at_least(sample->gyro.z, e->gyro_saturation)};
    bool gyro_usable[3];
    flags |=
        supervision_gyro_axes(&e->supervision, sample->sensor_flags, gyro_below_limit, gyro_usable);

    fx_vec3_t accel_a = filter_inverse_apply(&e->accel_a_filter, sample->accel_a, dt);
    fx_vec3_t accel_b = filter_inverse_apply(&e->accel_b_filter, sample->accel_b, dt);
    fx_vec3_t gyro = filter_inverse_apply(&e->gyro_filter, sample->gyro, dt);

    bool out_of_reach;
    fx_unit_t elbow_sine = fx_arm_elbow_sine(&e->arm, wrist, &out_of_reach);
    if (out_of_reach) {
        flags |= ESTIMATOR_FLAG_WRIST_OUT_OF_REACH;
    }
    fx_attitude_measurement_t measurement = {
        .gravity = gravity_from_two_points(e, accel_a, accel_b),
        .wrist = wrist,
        .wrist_upper_arm = fx_arm_wrist_in_upper_arm(&e->arm, elbow_sine),
    };
    /* The filter and the fit work in the board's axes (as the float build's). */
    if (!e->mount_is_identity) {
        measurement.wrist_upper_arm = fx_matrix_apply_transpose(
            (const fx_unit_t(*)[3])e->mount_matrix, measurement.wrist_upper_arm);
    }
    /* The fit's weights, but for gravity's off the axis (below). */
    const fx_attitude_solver_t *solver = &e->solver;
    fx_attitude_solver_t lever_weighted;
    if (e->lever.active) {
        /* As the float build: the rate is the gyro less the filter's bias (none before the
         * first fit, when dt is unchecked and each sample starts the motion again). */
        fx_angular_acceleration_t *motion = &e->angular_acceleration;
        fx_vec3_t rate = gyro;
        if (e->started) {
            rate = (fx_vec3_t){fx_sub(gyro.x, e->ekf.bias[0]), fx_sub(gyro.y, e->ekf.bias[1]),
                               fx_sub(gyro.z, e->ekf.bias[2])};
        } else {
            fx_angular_acceleration_reset(motion);
        }
        fx_angular_acceleration_update(motion, rate, gyro_usable, dt);
        int64_t dynamic[3];
        fx_lever_acceleration(&e->lever, motion->rate, motion->acceleration, dynamic);
        fx_vec3_t *g = &measurement.gravity;
        *g = (fx_vec3_t){fx_saturate(g->x - dynamic[0]), fx_saturate(g->y - dynamic[1]),
                         fx_saturate(g->z - dynamic[2])};
        /* The estimate's lag, a fraction of alpha x p_r, joins the gravity noise (as the
         * float build's). */
        lever_weighted = e->solver;
        lever_weighted.gravity_weight_sq = lever_gravity_weight_sq(e, motion->acceleration);
        solver = &lever_weighted;
    }
    fx_quat_t hand = fx_quat_normalise(sample->hand);
    /* The product with an identity offset is exact: skipped, the result is the same. */
    if (!e->handle_offset_is_identity) {
        hand = fx_quat_multiply(hand, e->handle_offset);
    }

    uint64_t gravity_sq = norm_sq(measurement.gravity);
    bool gate_condition = supervision_gate_condition(flags, gravity_sq < e->gravity_low_sq ||
                                                                gravity_sq > e->gravity_high_sq);
    if (gate_condition) {
        e->gate_remaining = e->gate_holdoff;
    }
    bool holding = e->gate_remaining > 0;
    if (!gate_condition) {
        /* Before the start dt is unchecked (as the float build's): a negative one counts as
         * no time rather than lengthening the hold-off past the format's 2 s. */
        fx_time_t elapsed = dt > 0 ? dt : 0;
        e->gate_remaining = e->gate_remaining > elapsed ? e->gate_remaining - elapsed : 0;
    }
    bool gated =
        supervision_gated(e->gate_enabled, gate_condition, holding, sample->sensor_flags, &flags);
    ESTIMATOR_PROFILE_STAGE(ESTIMATOR_STAGE_INPUT);

    if (e->started) {
        fx_ekf_predict_rate(&e->ekf, &e->process_noise, dt);
        ESTIMATOR_PROFILE_STAGE(ESTIMATOR_STAGE_PREDICT);
        fx_ekf_update_gyro(&e->ekf, gyro, e->gyro_variance, gyro_usable);
        ESTIMATOR_PROFILE_STAGE(ESTIMATOR_STAGE_UPDATE);
        fx_ekf_propagate_attitude(&e->ekf, dt);
        ESTIMATOR_PROFILE_STAGE(ESTIMATOR_STAGE_PREDICT);
        if (gated) {
            /* The gyro update moves the quaternion off unit length (its covariance with
             * the rate); the attitude update renormalises, and without one this must. */
            fx_ekf_normalise_attitude(&e->ekf);
            flags |= ESTIMATOR_FLAG_GYRO_ONLY;
        } else {
            fx_attitude_fit_t fit =
                fx_attitude_gauss_newton(solver, &measurement, e->ekf.q, e->gn_iterations);
            ESTIMATOR_PROFILE_STAGE(ESTIMATOR_STAGE_GAUSS_NEWTON);
            update_mismatch(e, fit.cost, dt);
            if (!e->attitude_noise_from_fit) {
                fx_ekf_update_attitude(&e->ekf, fit.attitude, e->attitude_variance);
            } else if (!fx_ekf_update_attitude_information(&e->ekf, fit.attitude,
                                                           (const int32_t(*)[3])fit.information,
                                                           fit.information_exp)) {
                flags |= ESTIMATOR_FLAG_GYRO_ONLY;
            }
            ESTIMATOR_PROFILE_STAGE(ESTIMATOR_STAGE_UPDATE);
        }
        if (fx_ekf_attitude_in_range(&e->ekf)) {
            e->time_since_start += dt;
            fx_posture_compute(&e->posture, upper_arm_attitude(e, e->ekf.q), elbow_sine, hand,
                               &e->posture, e->gimbal_sine);
            ESTIMATOR_PROFILE_STAGE(ESTIMATOR_STAGE_POSTURE);
        } else {
            /* A quaternion state near its format's rails would overflow the next step's
             * arithmetic: start again from this sample's own fit, and say so. */
            e->started = false;
            fx_angular_acceleration_reset(&e->angular_acceleration);
            flags = supervision_restarted(flags);
        }
    }

    if (!e->started) {
        if (gated) {
            return publish(e, supervision_waiting(flags), output);
        }
        fx_attitude_fit_t fit =
            fx_attitude_global_fit(solver, &measurement, e->gn_initial_iterations);
        fx_ekf_init(&e->ekf, fit.attitude, e->initial_rate_var, e->initial_bias_var,
                    e->initial_quat_var);
        e->started = true;
        e->time_since_start = 0;
        e->mismatch_level = 0;
        e->mismatch = false;
        fx_posture_compute(&e->posture, upper_arm_attitude(e, fit.attitude), elbow_sine, hand, NULL,
                           e->gimbal_sine);
    }
    flags = supervision_accepted(&e->supervision, flags, !(e->time_since_start < e->settle_time),
                                 e->mismatch, e->posture.gimbal_shoulder, e->posture.gimbal_wrist);
    return publish(e, flags, output);
}

/* ---------------------------------------------------------------------------------------
 * The float boundary. */

/* Largest float below 2^31. */
#define FLOAT_BELOW_2_31 2147483520.0f

static int32_t to_q(float value, int frac, uint32_t *flags)
{
    float scaled = ldexpf(value, frac);
    if (!(fabsf(scaled) <= FLOAT_BELOW_2_31)) {
        *flags |= FX_ESTIMATOR_INPUT_UNREPRESENTABLE;
        return 0;
    }
    return (int32_t)lrintf(scaled);
}

static fx_vec3_t vec_to_q(vec3_t v, int frac, uint32_t *flags)
{
    return (fx_vec3_t){to_q(v.x, frac, flags), to_q(v.y, frac, flags), to_q(v.z, frac, flags)};
}

void fx_estimator_sample_from_float(const estimator_sample_t *sample, fx_estimator_sample_t *out)
{
    uint32_t flags = sample->sensor_flags;
    /* A finite dt beyond the format is a gap longer than any max_gap_s: clamped, it still
     * restarts the estimator, as in the float build. */
    if (isfinite(sample->dt_s) && sample->dt_s >= 2.0f) {
        out->dt = FX_TIME_MAX;
    } else {
        out->dt = to_q(sample->dt_s, FX_TIME_FRAC, &flags);
    }
    out->gyro = vec_to_q(sample->gyro_radps, FX_RATE_FRAC, &flags);
    out->accel_a = vec_to_q(sample->accel_a_mps2, FX_ACCEL_FRAC, &flags);
    out->accel_b = vec_to_q(sample->accel_b_mps2, FX_ACCEL_FRAC, &flags);
    out->wrist = vec_to_q(sample->wrist_m, FX_LENGTH_FRAC, &flags);
    out->hand = (fx_quat_t){
        to_q(sample->hand.w, FX_UNIT_FRAC, &flags), to_q(sample->hand.x, FX_UNIT_FRAC, &flags),
        to_q(sample->hand.y, FX_UNIT_FRAC, &flags), to_q(sample->hand.z, FX_UNIT_FRAC, &flags)};
    out->sensor_flags = flags;
}

static float from_q(int32_t raw, int frac)
{
    return ldexpf((float)raw, -frac);
}

static quat_t quat_from_q(fx_quat_t q)
{
    return (quat_t){from_q(q.w, FX_UNIT_FRAC), from_q(q.x, FX_UNIT_FRAC), from_q(q.y, FX_UNIT_FRAC),
                    from_q(q.z, FX_UNIT_FRAC)};
}

void fx_estimator_output_to_float(const fx_estimator_output_t *output, estimator_output_t *out)
{
    out->qs = quat_from_q(output->qs);
    out->qe = quat_from_q(output->qe);
    out->qw = quat_from_q(output->qw);
    for (int i = 0; i < 7; i++) {
        out->theta_rad[i] = from_q(output->theta[i], FX_POSTURE_ANGLE_FRAC);
    }
    out->gyro_bias_radps = (vec3_t){from_q(output->gyro_bias.x, FX_RATE_FRAC),
                                    from_q(output->gyro_bias.y, FX_RATE_FRAC),
                                    from_q(output->gyro_bias.z, FX_RATE_FRAC)};
    out->flags = output->flags;
}
