/* The Kalman filter's steps (ekf.h, docs/method.md) in double precision, written densely
 * and independently of the block formulas both builds use: the reference the float and the
 * fixed-point filters' tests compare against. State order as in ekf.h: rate (3), bias (3),
 * quaternion w, x, y, z. Matrices are not const: C99 does not convert double[N][N] to
 * const double[N][N]. */
#ifndef ARMPOSE_REFERENCE_FILTER_H
#define ARMPOSE_REFERENCE_FILTER_H

#include "test_support.h"

#define REFERENCE_N 10

/* Rate half of the prediction: P' = A P A + diag(rate_var x 3, bias_var x 3, 0 x 4) with
 * A = diag(a x 3, 1 x 7); the rates of x (unless NULL) scaled by a. */
void reference_predict_rate(double x[REFERENCE_N], double p[REFERENCE_N][REFERENCE_N], double a,
                            double rate_var, double bias_var);
/* F of the attitude half, Q' = Q * dq at attitude q over dt: identity but for the quaternion
 * rows [dt/2 d(Q * [1, Omega])/d Omega, 0, Rm(dq)]. */
void reference_attitude_transition(quat_d q, quat_d dq, double dt,
                                   double f[REFERENCE_N][REFERENCE_N]);
/* out = F p F^T + diag(qd), averaged with its transpose (exactly symmetric); out may be p. */
void reference_sandwich(double f[REFERENCE_N][REFERENCE_N], double p[REFERENCE_N][REFERENCE_N],
                        const double qd[REFERENCE_N], double out[REFERENCE_N][REFERENCE_N]);
/* One scalar measurement row h with noise variance and the given innovation: x (unless NULL)
 * and p updated. */
void reference_update_row(double x[REFERENCE_N], double p[REFERENCE_N][REFERENCE_N],
                          const double h[REFERENCE_N], double variance, double innovation);

#endif
