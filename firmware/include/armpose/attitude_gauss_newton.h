/* Upper-arm attitude by Gauss-Newton on gravity and wrist position (eqs 18-32, corrected per
 * docs/method.md). The measurements are g (upper-arm axes) and w (base); the model
 * is g^ = R(Q)^T g0 with g0 = [0, 0, +g] and w^ = R(Q) w0'. The step is the Gibbs vector v of
 * Q+ = Q * [1 v], renormalised. Rows are weighted by 1/sigma so that m/s^2 and m mix by their
 * noise; sigma_g = sigma_w = 1 is the paper's unweighted cost. Working in upper-arm axes the
 * normal equations collapse to
 *   J^T W J = 4 wg^2 ([g^]x^T [g^]x) + 4 ww^2 ([w0']x^T [w0']x),
 *   J^T W r = 2 wg^2 (g^ x r_g) - 2 ww^2 (w0' x R^T r_w),
 * the closed form of eq 31 with dM(Q_v)/dv_i = -2 [e_i]x. */
#ifndef ARMPOSE_ATTITUDE_GAUSS_NEWTON_H
#define ARMPOSE_ATTITUDE_GAUSS_NEWTON_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/quaternion.h"

typedef struct {
    float gravity_weight; /* 1 / sigma_g, s^2/m */
    float wrist_weight;   /* 1 / sigma_w, 1/m */
    float damping;        /* Levenberg term relative to trace(J^T W J) / 3 */
    float step_tolerance; /* |v| below which the fit has converged */
    float gravity_mps2;
} attitude_solver_t;

typedef struct {
    vec3_t gravity;         /* measured g, upper-arm axes */
    vec3_t wrist;           /* measured w, base */
    vec3_t wrist_upper_arm; /* w0' from the elbow angle */
} attitude_measurement_t;

typedef struct {
    quat_t attitude;
    float cost; /* 1/2 of the weighted squared residual at attitude */
    /* J^T W J (damped) of the last step, upper-arm axes, in Gibbs-vector units: with weights
     * of 1/noise it is the inverse covariance of the fit's rotation (Gibbs ~ half-angle). */
    float information[3][3];
    uint32_t iterations;
    bool converged;
} attitude_fit_t;

/* Weighted cost 1/2 |W (y - y^(Q))|^2. */
float attitude_cost(const attitude_solver_t *solver, const attitude_measurement_t *measurement,
                    quat_t attitude);

/* At most max_iterations steps from start. */
attitude_fit_t attitude_gauss_newton(const attitude_solver_t *solver,
                                     const attitude_measurement_t *measurement, quat_t start,
                                     uint32_t max_iterations);

/* Global fit for the first sample: Gauss-Newton from the 12 rotations of the tetrahedral
 * group (no attitude is more than 63 degrees from one of them); the lowest cost wins. */
attitude_fit_t attitude_global_fit(const attitude_solver_t *solver,
                                   const attitude_measurement_t *measurement,
                                   uint32_t max_iterations);

#endif
