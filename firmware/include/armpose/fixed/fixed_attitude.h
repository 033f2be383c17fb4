/* Gauss-Newton attitude of attitude_gauss_newton.c in fixed point: the same closed-form
 * normal equations in upper-arm axes, the same Gibbs step, Levenberg damping and
 * tetrahedral global start, on the Q formats of fixed_point.h. */
#ifndef ARMPOSE_FIXED_ATTITUDE_H
#define ARMPOSE_FIXED_ATTITUDE_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/attitude_gauss_newton.h"
#include "armpose/fixed/fixed_point.h"

typedef struct {
    fx_scaled_t gravity_weight_sq; /* (1 / sigma_g)^2, s^4/m^2 */
    fx_scaled_t wrist_weight_sq;   /* (1 / sigma_w)^2, 1/m^2 */
    fx_scaled_t damping;           /* relative to trace(J^T W J) / 3 */
    fx_scaled_t step_tolerance_sq; /* |v|^2 below which the fit has converged */
    fx_accel_t gravity;            /* Q8.23 */
} fx_attitude_solver_t;

typedef struct {
    fx_vec3_t gravity;         /* Q8.23, measured g, upper-arm axes */
    fx_vec3_t wrist;           /* Q4.27, measured w, base */
    fx_vec3_t wrist_upper_arm; /* Q4.27, w0' */
} fx_attitude_measurement_t;

typedef struct {
    fx_quat_t attitude;
    fx_scaled_t cost; /* 1/2 weighted squared residual at attitude */
    /* J^T W J (damped) of the last step = information * 2^information_exp, symmetric, the
     * input format of fx_cholesky. */
    int32_t information[3][3];
    int information_exp;
    uint32_t iterations;
    bool converged;
} fx_attitude_fit_t;

/* The float solver's parameters in fixed point (configuration time). */
void fx_attitude_solver_from_float(fx_attitude_solver_t *solver, const attitude_solver_t *source);

fx_scaled_t fx_attitude_cost(const fx_attitude_solver_t *solver,
                             const fx_attitude_measurement_t *measurement, fx_quat_t attitude);

fx_attitude_fit_t fx_attitude_gauss_newton(const fx_attitude_solver_t *solver,
                                           const fx_attitude_measurement_t *measurement,
                                           fx_quat_t start, uint32_t max_iterations);

fx_attitude_fit_t fx_attitude_global_fit(const fx_attitude_solver_t *solver,
                                         const fx_attitude_measurement_t *measurement,
                                         uint32_t max_iterations);

#endif
