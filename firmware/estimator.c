#include "armpose/estimator.h"

#include <math.h>
#include <stddef.h>

#include "armpose/arm_kinematics.h"

/* The fraction of alpha x p_r the compensation may miss, for the fit's weights. */
#define LEVER_ALPHA_ERROR 0.5f

/* Build-time profiling hook, called at the end of each stretch of a step with the stage it
 * belongs to: a benchmark build defines it to read a cycle counter; everywhere else it is
 * nothing, so the core stays free of platform calls. */
#ifndef ESTIMATOR_PROFILE_STAGE
#define ESTIMATOR_PROFILE_STAGE(stage) ((void)0)
#endif

estimator_error_t estimator_validate(const estimator_config_t *config,
                                     estimator_config_fault_t *fault)
{
    return estimator_config_check(config, fault);
}

estimator_error_t estimator_init(estimator_t *estimator, const estimator_config_t *config)
{
    if (estimator == NULL) {
        return ESTIMATOR_ERROR_NULL;
    }
    estimator->started = false;
    estimator_error_t error = estimator_config_validate(config);
    if (error != ESTIMATOR_OK) {
        return error;
    }
    estimator->config = *config;
    /* Within 1e-3 of unit by the rules; exactly unit, as a rotation must be (the identity
     * stays the identity bit for bit). */
    estimator->config.mount = quat_normalise(config->mount);
    (void)two_point_gravity_init(&estimator->gravity, config->accel_a_m, config->accel_b_m);
    /* The readings, and so the compensation, are in the board's axes. */
    estimator->lever_board_m =
        quat_rotate_inverse(estimator->config.mount, estimator->gravity.lever_m);
    estimator->lever_length_m = vec3_norm(estimator->gravity.lever_m);
    estimator->gravity_variance = config->gn_gravity_sigma_mps2 * config->gn_gravity_sigma_mps2;
    estimator->max_wrist_distance_m =
        config->upper_arm_m + config->forearm_m + config->wrist_reach_margin_m;
    estimator->mismatch_rate = 1.0f / config->mismatch_time_constant_s;
    estimator->mismatch_clip = 3.0f * config->mismatch_cost_threshold;
    angular_acceleration_init(&estimator->angular_acceleration, config->angular_accel_bandwidth_hz);
    estimator->solver = (attitude_solver_t){
        .gravity_weight = 1.0f / config->gn_gravity_sigma_mps2,
        .wrist_weight = 1.0f / config->gn_wrist_sigma_m,
        .damping = config->gn_damping,
        .step_tolerance = config->gn_step_tolerance,
        .gravity_mps2 = config->gravity_mps2,
    };
    estimator->process_noise = (ekf_process_noise_t){
        .rate_time_constant_s = config->rate_time_constant_s,
        .rate_sigma_radps = config->rate_sigma_radps,
        .bias_walk_radps_rthz = config->bias_walk_radps_rthz,
        .quat_walk_rthz = config->quat_walk_rthz,
    };
    estimator->gimbal_sine = sinf(config->gimbal_flag_rad);
    estimator->mount_inverse = quat_conjugate(estimator->config.mount);
    estimator->accel_saturation_mps2 = config->saturation_fraction * config->accel_range_mps2;
    estimator->gyro_saturation_radps = config->saturation_fraction * config->gyro_range_radps;
    estimator->gyro_variance = config->gyro_sigma_radps * config->gyro_sigma_radps;
    estimator->attitude_variance = config->attitude_sigma * config->attitude_sigma;
    sensor_filter_inverse_init(&estimator->accel_a_filter, config->accel_filter_hz);
    sensor_filter_inverse_init(&estimator->accel_b_filter, config->accel_filter_hz);
    sensor_filter_inverse_init(&estimator->gyro_filter, config->gyro_filter_hz);
    estimator_reset(estimator);
    return ESTIMATOR_OK;
}

void estimator_reset(estimator_t *estimator)
{
    sensor_filter_inverse_reset(&estimator->accel_a_filter);
    sensor_filter_inverse_reset(&estimator->accel_b_filter);
    sensor_filter_inverse_reset(&estimator->gyro_filter);
    angular_acceleration_reset(&estimator->angular_acceleration);
    estimator->posture = (posture_t){
        .qs = QUAT_IDENTITY,
        .qe = QUAT_IDENTITY,
        .qw = QUAT_IDENTITY,
    };
    supervision_reset(&estimator->supervision);
    estimator->pending_dt_s = 0.0f;
    estimator->last_wrist_m = (vec3_t){0.0f, 0.0f, 0.0f};
    estimator->wrist_age_s = 0.0f;
    estimator->gate_remaining_s = 0.0f;
    estimator->time_since_start_s = 0.0f;
    estimator->mismatch_level = 0.0f;
    estimator->mismatch = false;
    estimator->started = false;
}

static bool vec3_finite(vec3_t v)
{
    return isfinite(v.x) && isfinite(v.y) && isfinite(v.z);
}

/* dt is the time since the previous accepted sample (the sample's own and any rejected
 * since), checked once the estimator has started: before, there is no previous sample. */
static bool sample_acceptable(const estimator_t *estimator, const estimator_sample_t *s, float dt)
{
    const estimator_config_t *c = &estimator->config;
    if (!vec3_finite(s->gyro_radps) || !vec3_finite(s->accel_a_mps2) ||
        !vec3_finite(s->accel_b_mps2) || !vec3_finite(s->wrist_m) || !isfinite(s->hand.w) ||
        !isfinite(s->hand.x) || !isfinite(s->hand.y) || !isfinite(s->hand.z)) {
        return false;
    }
    if (estimator->started && !(s->dt_s > 0.0f && isfinite(s->dt_s) && dt >= ESTIMATOR_MIN_DT_S)) {
        return false;
    }
    float wrist_distance = vec3_norm(vec3_sub(s->wrist_m, c->shoulder_m));
    if (!(wrist_distance >= c->min_wrist_distance_m &&
          wrist_distance <= estimator->max_wrist_distance_m)) {
        return false;
    }
    /* A gap long enough to restart has no previous wrist to compare with. */
    if (estimator->started && dt <= c->max_gap_s &&
        vec3_norm(vec3_sub(s->wrist_m, estimator->last_wrist_m)) >
            c->max_wrist_speed_mps * (estimator->wrist_age_s + dt) + ESTIMATOR_WRIST_SLACK_M) {
        return false;
    }
    return vec3_norm(s->accel_a_mps2) <= c->max_accel_mps2 &&
           vec3_norm(s->accel_b_mps2) <= c->max_accel_mps2 &&
           vec3_norm(s->gyro_radps) <= c->max_rate_radps &&
           fabsf(quat_norm(s->hand) - 1.0f) <= c->hand_norm_tolerance;
}

static bool exceeds(vec3_t v, float limit)
{
    return fabsf(v.x) >= limit || fabsf(v.y) >= limit || fabsf(v.z) >= limit;
}

/* The posture of the last good sample (identity before the first) with the given flags. */
static uint32_t publish(const estimator_t *estimator, uint32_t flags, estimator_output_t *output)
{
    const posture_t *posture = &estimator->posture;
    output->qs = posture->qs;
    output->qe = posture->qe;
    output->qw = posture->qw;
    for (int i = 0; i < 7; i++) {
        output->theta_rad[i] = posture->theta_rad[i];
    }
    output->gyro_bias_radps =
        estimator->started ? ekf_bias(&estimator->ekf) : (vec3_t){0.0f, 0.0f, 0.0f};
    output->flags = flags;
    return flags;
}

static uint32_t reject(estimator_t *estimator, const estimator_sample_t *sample,
                       estimator_output_t *output)
{
    if (estimator->started && sample->dt_s > 0.0f && isfinite(sample->dt_s)) {
        estimator->pending_dt_s += sample->dt_s;
    }
    return publish(estimator, supervision_rejected(&estimator->supervision, estimator->started),
                   output);
}

/* Each sample's cost is clipped at three times the threshold: an impact's few samples cost
 * thousands and would flag a correct session, a slip's lasting residual costs tens. Held
 * while the gate holds the fit back: a slip does not end because the arm hit a wall. */
static void update_mismatch(estimator_t *estimator, float cost, float dt)
{
    const estimator_config_t *c = &estimator->config;
    float gain = fminf(dt * estimator->mismatch_rate, 1.0f);
    float clipped = fminf(cost, estimator->mismatch_clip);
    estimator->mismatch_level += (clipped - estimator->mismatch_level) * gain;
    float threshold =
        estimator->mismatch ? 0.5f * c->mismatch_cost_threshold : c->mismatch_cost_threshold;
    estimator->mismatch = estimator->mismatch_level > threshold;
}

uint32_t estimator_update(estimator_t *estimator, const estimator_sample_t *sample,
                          estimator_output_t *output)
{
    const estimator_config_t *c = &estimator->config;
    float dt = sample->dt_s + estimator->pending_dt_s;
    if (!sample_acceptable(estimator, sample, dt)) {
        return reject(estimator, sample, output);
    }
    uint32_t flags = supervision_front_end_flags(sample->sensor_flags);
    estimator->pending_dt_s = 0.0f;
    if (estimator->started && dt > c->max_gap_s) {
        estimator_reset(estimator);
        flags |= ESTIMATOR_FLAG_RESTARTED;
    }
    /* After the restart, which forgets the wrist. A stale pose repeats an old wrist: the
     * next fresh one is judged against the last fresh one, over all the time since. */
    if (sample->sensor_flags & ESTIMATOR_INPUT_POSE_STALE) {
        estimator->wrist_age_s += dt;
    } else {
        estimator->last_wrist_m = sample->wrist_m;
        estimator->wrist_age_s = 0.0f;
    }

    /* Saturation is judged on what the sensors put out, before the filter inversion. */
    float accel_limit = estimator->accel_saturation_mps2;
    float gyro_limit = estimator->gyro_saturation_radps;
    if (exceeds(sample->accel_a_mps2, accel_limit) || exceeds(sample->accel_b_mps2, accel_limit)) {
        flags |= ESTIMATOR_FLAG_ACCEL_SATURATED;
    }
    const bool gyro_below_limit[3] = {fabsf(sample->gyro_radps.x) < gyro_limit,
                                      fabsf(sample->gyro_radps.y) < gyro_limit,
                                      fabsf(sample->gyro_radps.z) < gyro_limit};
    bool gyro_usable[3];
    flags |= supervision_gyro_axes(&estimator->supervision, sample->sensor_flags, gyro_below_limit,
                                   gyro_usable);

    vec3_t accel_a =
        sensor_filter_inverse_apply(&estimator->accel_a_filter, sample->accel_a_mps2, dt);
    vec3_t accel_b =
        sensor_filter_inverse_apply(&estimator->accel_b_filter, sample->accel_b_mps2, dt);
    vec3_t gyro = sensor_filter_inverse_apply(&estimator->gyro_filter, sample->gyro_radps, dt);

    bool out_of_reach;
    /* The robot reports the wrist in its own frame; the arm's geometry is about the
     * shoulder centre. */
    vec3_t wrist = vec3_sub(sample->wrist_m, c->shoulder_m);
    float elbow_sine = arm_elbow_sine(wrist, c->upper_arm_m, c->forearm_m, &out_of_reach);
    if (out_of_reach) {
        flags |= ESTIMATOR_FLAG_WRIST_OUT_OF_REACH;
    }
    attitude_measurement_t measurement = {
        .gravity = two_point_gravity(&estimator->gravity, accel_a, accel_b),
        .wrist = wrist,
        /* The filter and the fit work in the board's axes, where the gyros measure and
         * their biases live: the wrist model turns with the mounting, not the readings. */
        .wrist_upper_arm = quat_rotate_inverse(
            c->mount, arm_wrist_in_upper_arm(elbow_sine, c->upper_arm_m, c->forearm_m)),
    };
    /* The fit's weights, but for gravity's off the axis (below). */
    const attitude_solver_t *solver = &estimator->solver;
    attitude_solver_t lever_weighted;
    if (estimator->lever_length_m > 0.0f) {
        /* Points off the humeral axis: their common offset feels the arm's rotation. The
         * rate is the gyro less the filter's bias (none yet before the first fit). */
        vec3_t bias = estimator->started ? ekf_bias(&estimator->ekf) : (vec3_t){0.0f, 0.0f, 0.0f};
        angular_acceleration_t *motion = &estimator->angular_acceleration;
        if (!estimator->started) {
            /* Before the first fit dt is unchecked: each sample starts the motion again. */
            angular_acceleration_reset(motion);
        }
        angular_acceleration_update(motion, vec3_sub(gyro, bias), gyro_usable, dt);
        measurement.gravity =
            vec3_sub(measurement.gravity,
                     two_point_lever_acceleration(estimator->lever_board_m, motion->rate_radps,
                                                  motion->acceleration_radps2));
        /* The estimate lags what changes fast (an impact rings at 10-20 Hz with hundreds
         * of rad/s^2): its error, a fraction of alpha x p_r, joins the gravity noise, so
         * that the fit leans on the wrist then and its cost stays a measure of the model. */
        float lever_sigma =
            LEVER_ALPHA_ERROR * vec3_norm(motion->acceleration_radps2) * estimator->lever_length_m;
        lever_weighted = estimator->solver;
        lever_weighted.gravity_weight =
            1.0f / sqrtf(estimator->gravity_variance + lever_sigma * lever_sigma);
        solver = &lever_weighted;
    }
    quat_t hand = quat_multiply(quat_normalise(sample->hand), c->handle_offset);

    bool gate_condition = supervision_gate_condition(
        flags, fabsf(vec3_norm(measurement.gravity) - c->gravity_mps2) > c->gravity_gate_mps2);
    if (gate_condition) {
        estimator->gate_remaining_s = c->gate_holdoff_s;
    }
    bool holding = estimator->gate_remaining_s > 0.0f;
    if (!gate_condition) {
        estimator->gate_remaining_s = fmaxf(0.0f, estimator->gate_remaining_s - dt);
    }
    bool gated =
        supervision_gated(c->gate_enabled, gate_condition, holding, sample->sensor_flags, &flags);
    ESTIMATOR_PROFILE_STAGE(ESTIMATOR_STAGE_INPUT);

    if (estimator->started) {
        ekf_predict_rate(&estimator->ekf, &estimator->process_noise, dt);
        ESTIMATOR_PROFILE_STAGE(ESTIMATOR_STAGE_PREDICT);
        ekf_update_gyro(&estimator->ekf, gyro, estimator->gyro_variance, gyro_usable);
        ESTIMATOR_PROFILE_STAGE(ESTIMATOR_STAGE_UPDATE);
        ekf_propagate_attitude(&estimator->ekf, dt);
        ESTIMATOR_PROFILE_STAGE(ESTIMATOR_STAGE_PREDICT);
        if (gated) {
            flags |= ESTIMATOR_FLAG_GYRO_ONLY;
        } else {
            attitude_fit_t fit = attitude_gauss_newton(
                solver, &measurement, ekf_attitude(&estimator->ekf), c->gn_iterations);
            ESTIMATOR_PROFILE_STAGE(ESTIMATOR_STAGE_GAUSS_NEWTON);
            update_mismatch(estimator, fit.cost, dt);
            if (!c->attitude_noise_from_fit) {
                ekf_update_attitude(&estimator->ekf, fit.attitude, estimator->attitude_variance);
            } else if (!ekf_update_attitude_information(&estimator->ekf, fit.attitude,
                                                        fit.information)) {
                /* A degenerate fit carries no attitude information: do not pretend it does. */
                flags |= ESTIMATOR_FLAG_GYRO_ONLY;
            }
            ESTIMATOR_PROFILE_STAGE(ESTIMATOR_STAGE_UPDATE);
        }
        if (ekf_state_usable(&estimator->ekf)) {
            /* The gyro update moves the quaternion through its covariance with the rate,
             * off unit length by as much as a large innovation makes it; the attitude
             * update renormalises, and without one this step must. */
            if (flags & ESTIMATOR_FLAG_GYRO_ONLY) {
                ekf_normalise_attitude(&estimator->ekf);
            }
            estimator->time_since_start_s += dt;
            posture_compute(&estimator->posture,
                            quat_multiply(ekf_attitude(&estimator->ekf), estimator->mount_inverse),
                            elbow_sine, hand, &estimator->posture, estimator->gimbal_sine);
            ESTIMATOR_PROFILE_STAGE(ESTIMATOR_STAGE_POSTURE);
        } else {
            /* No input that passed the checks should get here; if one does, start again
             * from this sample's own fit rather than publish a state that is not a pose. */
            estimator->started = false;
            angular_acceleration_reset(&estimator->angular_acceleration);
            flags = supervision_restarted(flags);
        }
    }

    if (!estimator->started) {
        if (gated) {
            /* No attitude to start from: wait for a sample the gate lets through. */
            return publish(estimator, supervision_waiting(flags), output);
        }
        attitude_fit_t fit = attitude_global_fit(solver, &measurement, c->gn_initial_iterations);
        ekf_init(&estimator->ekf, fit.attitude, c->initial_rate_var, c->initial_bias_var,
                 c->initial_quat_var);
        estimator->started = true;
        estimator->time_since_start_s = 0.0f;
        estimator->mismatch_level = 0.0f;
        estimator->mismatch = false;
        posture_compute(&estimator->posture, quat_multiply(fit.attitude, estimator->mount_inverse),
                        elbow_sine, hand, NULL, estimator->gimbal_sine);
    }
    flags = supervision_accepted(
        &estimator->supervision, flags, !(estimator->time_since_start_s < c->settle_time_s),
        estimator->mismatch, estimator->posture.gimbal_shoulder, estimator->posture.gimbal_wrist);
    return publish(estimator, flags, output);
}

bool estimator_started(const estimator_t *estimator)
{
    return estimator->started;
}
