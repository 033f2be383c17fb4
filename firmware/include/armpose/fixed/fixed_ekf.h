/* The Kalman filter of ekf.c in fixed point: state rate and bias in Q5.26, quaternion in
 * Q1.30, covariance in fixed_cov.h's scaled form. Same step order:
 *   fx_ekf_predict_rate -> fx_ekf_update_gyro -> fx_ekf_propagate_attitude -> attitude update.
 * The measurement rows of one update have independent noise (the gyro axes; the information
 * update is whitened to unit noise first), so they are applied in sequence, which for such
 * rows is ekf.c's batch update, in one pass over the covariance (fx_cov_update_rows). */
#ifndef ARMPOSE_FIXED_EKF_H
#define ARMPOSE_FIXED_EKF_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/ekf.h"
#include "armpose/fixed/fixed_cov.h"
#include "armpose/fixed/fixed_point.h"

typedef struct {
    fx_scaled_t inverse_time_constant; /* 1 / tau, 1/s */
    fx_scaled_t rate_sigma_sq;         /* stationary rate variance, rad^2/s^2 */
    fx_scaled_t bias_walk_sq;          /* rad^2/s^3 */
    fx_scaled_t quat_walk_sq;          /* 1/s */
} fx_ekf_process_noise_t;

typedef struct {
    fx_rate_t rate[3]; /* Q5.26 */
    fx_rate_t bias[3]; /* Q5.26 */
    fx_quat_t q;       /* Q1.30, unit */
    fx_cov_t cov;
    /* Discrete process model for cached_dt, recomputed only when dt changes. */
    fx_time_t cached_dt;
    fx_unit_t rate_decay;
    fx_scaled_t rate_var;
    fx_scaled_t bias_var;
    fx_scaled_t quat_var;
} fx_ekf_t;

/* Configuration time. */
void fx_ekf_process_noise_from_float(fx_ekf_process_noise_t *noise,
                                     const ekf_process_noise_t *source);

void fx_ekf_init(fx_ekf_t *ekf, fx_quat_t attitude, fx_scaled_t rate_var, fx_scaled_t bias_var,
                 fx_scaled_t quat_var);
/* dt in Q1.30 s, 0 < dt < 2. */
void fx_ekf_predict_rate(fx_ekf_t *ekf, const fx_ekf_process_noise_t *noise, fx_time_t dt);
void fx_ekf_propagate_attitude(fx_ekf_t *ekf, fx_time_t dt);
/* gyro in Q5.26. */
void fx_ekf_update_gyro(fx_ekf_t *ekf, fx_vec3_t gyro, fx_scaled_t variance,
                        const bool use_axis[3]);
void fx_ekf_update_attitude(fx_ekf_t *ekf, fx_quat_t attitude, fx_scaled_t variance);
/* information = information * 2^information_exp (fx_attitude_fit_t's form). False, the
 * filter untouched, when it is not positive definite. Also false, unlike ekf.c's
 * all-or-nothing batch, when a whitened row meets s <= 0 (possible only once the covariance
 * has lost definiteness): that row is skipped and the others are applied. */
bool fx_ekf_update_attitude_information(fx_ekf_t *ekf, fx_quat_t attitude,
                                        const int32_t information[3][3], int information_exp);

/* For a step without an attitude update (which renormalises). */
void fx_ekf_normalise_attitude(fx_ekf_t *ekf);
/* Whether the quaternion state is clear of its format's rails (no component at +-2) and
 * near unit length: what the next step's arithmetic needs. */
bool fx_ekf_attitude_in_range(const fx_ekf_t *ekf);

#endif
