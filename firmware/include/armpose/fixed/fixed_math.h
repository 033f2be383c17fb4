/* Fixed-point versions of the numeric functions the estimator pipeline uses (the float
 * build's sqrtf, 1/sqrtf, atan2f, asinf, sinf/cosf, expf, quaternion algebra, and the small
 * symmetric solves of Gauss-Newton and of the attitude-information whitening). Error bounds,
 * measured against double over each function's whole input range by
 * tests/test_fixed_math.c, are tabulated in README.md here.
 *
 * What the pipeline does not need is not here: acos (posture.c's middle sine is a product
 * of square roots, zxz_from_quat uses atan2 only) and a general division (every division of
 * the float build is 1/norm, 1/sqrt(pivot) or a configuration-time constant). */
#ifndef ARMPOSE_FIXED_MATH_H
#define ARMPOSE_FIXED_MATH_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/fixed/fixed_point.h"

/* 1 / sqrt(m / 2^32) in Q1.30 for m in [2^30, 2^32): a seed table and three Newton steps,
 * no division, within an LSB. */
uint32_t fx_rsqrt_mantissa(uint32_t m);
/* floor(sqrt(x)) and round(sqrt(x)) (the latter saturated at UINT32_MAX), exact. */
uint32_t fx_isqrt64(uint64_t x);
uint32_t fx_sqrt_round64(uint64_t x);
/* sqrt of a non-negative value of frac <= 32 fractional bits, same format; 0 for x < 0. */
int32_t fx_sqrt(int32_t x, int frac);

/* 1 / sqrt(x) for x > 0 (the zero scalar for x <= 0). */
fx_scaled_t fx_rsqrt(fx_scaled_t x);

/* atan2(y, x) in Q2.29, (-pi, pi]; y and x in any one common format (the ratio is what
 * counts); 0 for (0, 0). */
fx_angle_t fx_atan2(int32_t y, int32_t x);
/* asin(s) in Q2.29 for s in Q1.30, clamped to [-1, 1] first. */
fx_angle_t fx_asin(fx_unit_t s);
/* sin and cos in Q1.30 of any Q2.29 angle (the format spans [-4, 4), beyond +-pi). */
void fx_sincos(fx_angle_t angle, fx_unit_t *sine, fx_unit_t *cosine);
/* exp(-x) in Q1.30 for x >= 0 in Q5.26 (1 for x <= 0): the discrete decay of the rate model
 * and of the sensor-filter inversion, exp(-dt / tau). */
fx_unit_t fx_exp_neg(int32_t x_q26);

/* Quaternions, Q1.30. Products round once per component (int64 sums). */
fx_quat_t fx_quat_multiply(fx_quat_t p, fx_quat_t q);
fx_quat_t fx_quat_conjugate(fx_quat_t q);
/* p . q in Q5.58, each product rounded. */
int64_t fx_quat_dot(fx_quat_t p, fx_quat_t q);
/* Unit quaternion in the direction of q; identity for a zero q. */
fx_quat_t fx_quat_normalise(fx_quat_t q);
/* R(q) v and R(q)^T v for a unit q; v in any format, the result in the same (saturated). */
fx_vec3_t fx_quat_rotate(fx_quat_t q, fx_vec3_t v);
fx_vec3_t fx_quat_rotate_inverse(fx_quat_t q, fx_vec3_t v);
/* R^T v for an R of fx_quat_to_matrix: fx_quat_rotate_inverse with the matrix kept. */
fx_vec3_t fx_matrix_apply_transpose(const fx_unit_t m[3][3], fx_vec3_t v);
/* Row-major R(q) in Q1.30 for a unit q. */
void fx_quat_to_matrix(fx_quat_t q, fx_unit_t m[3][3]);
/* Unit quaternion of the rotation vector r in Q2.29 radians (|r| < 4 per component). */
fx_quat_t fx_quat_from_rotation_vector(fx_vec3_t r);

/* Cholesky factor of a symmetric n x n (n <= 4) matrix A = a * 2^a_exp (a raw int32, any
 * magnitudes: a is first rescaled so that its largest diagonal is in [1/4, 1)). Produces
 * L = l * 2^(*l_exp - 30) with l in Q1.30 (|l| <= 1), and the reciprocal of each pivot of
 * l, l_jj / 2^30, in inv_pivot.
 * False unless A is positive definite to the working precision (a pivot <= 0): the
 * measured accuracy is in README.md. */
#define FX_SOLVE_MAX 4
bool fx_cholesky(int n, const int32_t a[FX_SOLVE_MAX][FX_SOLVE_MAX], int a_exp,
                 int32_t l[FX_SOLVE_MAX][FX_SOLVE_MAX], fx_scaled_t inv_pivot[FX_SOLVE_MAX],
                 int *l_exp);
/* x = A^-1 b from fx_cholesky's factor of A. */
void fx_cholesky_solve(int n, const int32_t l[FX_SOLVE_MAX][FX_SOLVE_MAX],
                       const fx_scaled_t inv_pivot[FX_SOLVE_MAX], int l_exp,
                       const fx_scaled_t b[FX_SOLVE_MAX], fx_scaled_t x[FX_SOLVE_MAX]);

#endif
