/* The EKF covariance of the fixed-point build: the recursion of ekf.c (rate decay, attitude
 * propagation, linear measurement rows) on a representation with the dynamic range that a
 * single Q format lacks. Why this one: README.md in this folder, section "Covariance".
 *
 *   P = S M S,  S = diag(2^e_g(i)),  M = m / 2^30 with m int32,
 *
 * one exponent per group of states: each rate and each bias state alone, the four quaternion
 * components together (a rotation mixes them every step, and one shared exponent keeps it
 * an exact Q1.30 matrix in scaled coordinates). After every operation each group's exponent
 * is reset so that the group's largest diagonal of m lies in [2^28, 2^30); positive
 * definiteness then bounds every |m_ij| by 2^30, leaving one bit of headroom in int32.
 * Every entry keeps 28-30 significant bits relative to its own states' spread, whatever
 * the variances (1e-15 process noise against 1 initial rate variance). m is kept exactly
 * symmetric: only the upper triangle is computed and it is mirrored.
 *
 * Measurement rows are applied one at a time (independent noise: the gyro axes, the
 * whitened attitude-information rows, an isotropic attitude): for diagonal R this is the
 * same update as ekf.c's batch with the Cholesky factor of S, at the same multiply count,
 * and it needs no fixed-point S matrix, only one scalar 1/sqrt(s) per row. */
#ifndef ARMPOSE_FIXED_COV_H
#define ARMPOSE_FIXED_COV_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/fixed/fixed_point.h"

#define FX_COV_N 10
#define FX_COV_RATE 0
#define FX_COV_BIAS 3
#define FX_COV_QUAT 6
#define FX_COV_GROUPS 7
#define FX_COV_MAX_ROWS 4

typedef struct {
    int32_t m[FX_COV_N][FX_COV_N];
    int32_t e[FX_COV_GROUPS];
} fx_cov_t;

/* Group of state i: its own for rate and bias, one for the quaternion. */
int fx_cov_group(int i);

/* Diagonal P = diag(rate_var I3, bias_var I3, quat_var I4); each variance > 0. */
void fx_cov_init(fx_cov_t *cov, fx_scaled_t rate_var, fx_scaled_t bias_var, fx_scaled_t quat_var);
/* P_ij. */
fx_scaled_t fx_cov_get(const fx_cov_t *cov, int i, int j);

/* ekf_predict_rate's covariance half: the rate rows and columns times decay (Q1.30, in
 * [0, 1]), then rate_var added to the rate diagonal and bias_var to the bias diagonal. */
void fx_cov_predict_rate(fx_cov_t *cov, fx_unit_t decay, fx_scaled_t rate_var,
                         fx_scaled_t bias_var);

/* ekf_propagate_attitude's covariance half, P' = F P F^T + quat_var I on the quaternion
 * block, with F's blocks B = h L(q)[:, 1:] (h = dt / 2 in Q1.30 seconds) and M = Rm(dq)
 * for the state q before the step and its increment dq. */
void fx_cov_propagate(fx_cov_t *cov, fx_quat_t q, fx_quat_t dq, fx_time_t h, fx_scaled_t quat_var);

/* One measurement row z = h x + v, var(v) = noise_var > 0, with h_k = h[k] 2^(h_exp - 30):
 * P -= P h^T h P / s with s = h P h^T + noise_var, and dx = P h^T innovation / s (the state
 * correction, physical units; the caller adds it and forms the next row's innovation from
 * the corrected state). False, P untouched and dx zero, for a zero row or s <= 0. */
bool fx_cov_update(fx_cov_t *cov, const int32_t h[FX_COV_N], int h_exp, fx_scaled_t noise_var,
                   fx_scaled_t innovation, fx_scaled_t dx[FX_COV_N]);

/* Up to FX_COV_MAX_ROWS rows of independent noise in sequence, each as fx_cov_update from
 * the covariance and state the previous rows left, with innovation[r] formed from the state
 * before the first row (the rows are linear: the chaining is done here, in scaled
 * arithmetic, not through a rounded state). The covariance is written in one pass and the
 * correction returned directly in each state's Q format: dx[i] in units of 2^-frac[i]
 * (saturated). A zero row or one with s <= 0 is skipped. Returns the rows applied. */
int fx_cov_update_rows(fx_cov_t *cov, int rows, const int32_t h[][FX_COV_N], const int h_exp[],
                       const fx_scaled_t noise_var[], const fx_scaled_t innovation[],
                       const int frac[FX_COV_N], int32_t dx[FX_COV_N]);

#endif
