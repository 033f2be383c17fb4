/* Kalman filter of section 2.6 over x = [Omega (3), b (3), Q_s (4)] with the corrections of
 * docs/method.md: stable Gauss-Markov rate, bias random walk, Q' = Q * exp(Omega dt),
 * linear measurements z = G x (eq 39) applied in batches of rows, one pass over P each, P
 * kept symmetric. */
#ifndef ARMPOSE_EKF_H
#define ARMPOSE_EKF_H

#include <stdbool.h>

#include "armpose/quaternion.h"

#define EKF_STATE_SIZE 10
#define EKF_RATE 0
#define EKF_BIAS 3
#define EKF_QUAT 6
/* Floats that one vector operation of the target handles: 4 where the compiler vectorises
 * float loops (x86-64 SSE, NEON), 1 on a scalar FPU such as the Cortex-M4F's or in soft
 * float. Rows of P are padded to whole vectors (the padding stays zero) so that the row
 * passes need no scalar tail; a scalar target pays for no padding. The stride is part of
 * ekf_t's layout: every file that includes this header must be compiled for the same
 * target (or with the same -DEKF_VECTOR_WIDTH). */
#ifndef EKF_VECTOR_WIDTH
#if defined(__SSE__) || defined(__ARM_NEON)
#define EKF_VECTOR_WIDTH 4
#else
#define EKF_VECTOR_WIDTH 1
#endif
#endif
#define EKF_ROW_STRIDE \
    ((EKF_STATE_SIZE + EKF_VECTOR_WIDTH - 1) / EKF_VECTOR_WIDTH * EKF_VECTOR_WIDTH)

typedef struct {
    float rate_time_constant_s;
    float rate_sigma_radps;
    float bias_walk_radps_rthz;
    float quat_walk_rthz;
} ekf_process_noise_t;

typedef struct {
    float x[EKF_STATE_SIZE];
    float p[EKF_STATE_SIZE][EKF_ROW_STRIDE];
    /* Discrete process model for cached_dt_s, recomputed only when dt changes. */
    float cached_dt_s;
    float rate_decay;
    float rate_var;
    float bias_var;
    float quat_var;
} ekf_t;

void ekf_init(ekf_t *ekf, quat_t attitude, float rate_var, float bias_var, float quat_var);
/* The prediction comes in two halves so that the gyro sample of an interval can drive the
 * attitude over that same interval: the inverted sensor filter returns the mean rate over
 * the sample period, and integrating the previous sample's rate instead would lag the
 * attitude by a whole period (1 ms, ~1e-3 rad at 1 rad/s). A step is
 *   ekf_predict_rate -> ekf_update_gyro -> ekf_propagate_attitude -> ekf_update_attitude.
 * Rate: Omega' = a Omega with a = exp(-dt/tau) (stable Gauss-Markov), b' = b. */
void ekf_predict_rate(ekf_t *ekf, const ekf_process_noise_t *noise, float dt_s);
/* Attitude: Q' = Q * exp(Omega dt), body rate on the right (docs/method.md). */
void ekf_propagate_attitude(ekf_t *ekf, float dt_s);
/* Gyro measurement xi = Omega + b + n for the axes with use_axis set. */
void ekf_update_gyro(ekf_t *ekf, vec3_t gyro_radps, float variance, const bool use_axis[3]);
/* Attitude measurement; q is sign-aligned with the state first (double cover). The state
 * quaternion is renormalised after the update. */
void ekf_update_attitude(ekf_t *ekf, quat_t attitude, float variance);

/* Attitude measurement with its own inverse covariance (upper-arm axes, Gibbs-vector units,
 * e.g. attitude_fit_t.information). The measured rotation relative to the state,
 * v = vec(Q* q), is whitened by the Cholesky factor of the information, information = C C^T:
 * z = C^T v with unit noise, h(Q') = C^T vec(Q* Q'), one three-row update. Unlike the
 * isotropic form this trusts each axis as much as the fit does: the wrist pins two axes far
 * better than gravity pins the swivel. Returns false, leaving the filter untouched, when
 * the information is not positive definite. information is only read (not const: C99 does
 * not convert float[3][3] to const float[3][3]). */
bool ekf_update_attitude_information(ekf_t *ekf, quat_t attitude, float information[3][3]);

quat_t ekf_attitude(const ekf_t *ekf);
/* For a step without an attitude update (which renormalises). */
void ekf_normalise_attitude(ekf_t *ekf);
/* Whether every state is finite and the quaternion near unit length. */
bool ekf_state_usable(const ekf_t *ekf);
vec3_t ekf_rate(const ekf_t *ekf);
vec3_t ekf_bias(const ekf_t *ekf);

#endif
