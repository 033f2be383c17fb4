#include "armpose/attitude_gauss_newton.h"

#include <math.h>

typedef struct {
    vec3_t gravity_residual;  /* g - g^, upper-arm axes */
    vec3_t wrist_residual;    /* R^T (w - w^), upper-arm axes */
    vec3_t predicted_gravity; /* g^ */
} residuals_t;

static residuals_t residuals(const attitude_solver_t *solver,
                             const attitude_measurement_t *measurement, quat_t attitude)
{
    residuals_t r;
    r.predicted_gravity = quat_rotate_inverse(attitude, (vec3_t){0.0f, 0.0f, solver->gravity_mps2});
    r.gravity_residual = vec3_sub(measurement->gravity, r.predicted_gravity);
    r.wrist_residual =
        vec3_sub(quat_rotate_inverse(attitude, measurement->wrist), measurement->wrist_upper_arm);
    return r;
}

static float weighted_cost(const attitude_solver_t *solver, const residuals_t *r)
{
    float wg2 = solver->gravity_weight * solver->gravity_weight;
    float ww2 = solver->wrist_weight * solver->wrist_weight;
    return 0.5f * (wg2 * vec3_dot(r->gravity_residual, r->gravity_residual) +
                   ww2 * vec3_dot(r->wrist_residual, r->wrist_residual));
}

float attitude_cost(const attitude_solver_t *solver, const attitude_measurement_t *measurement,
                    quat_t attitude)
{
    residuals_t r = residuals(solver, measurement, attitude);
    return weighted_cost(solver, &r);
}

/* Adds scale * (|u|^2 I - u u^T) = scale * [u]x^T [u]x to the symmetric a. */
static void add_cross_gram(float a[3][3], vec3_t u, float scale)
{
    const float c[3] = {u.x, u.y, u.z};
    float n2 = vec3_dot(u, u);
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            a[i][j] += scale * ((i == j ? n2 : 0.0f) - c[i] * c[j]);
        }
    }
}

/* Solves a x = b for a symmetric positive definite 3x3 a by its adjugate. */
static bool solve3(float a[3][3], vec3_t b, vec3_t *x)
{
    float c00 = a[1][1] * a[2][2] - a[1][2] * a[2][1];
    float c01 = a[1][2] * a[2][0] - a[1][0] * a[2][2];
    float c02 = a[1][0] * a[2][1] - a[1][1] * a[2][0];
    float det = a[0][0] * c00 + a[0][1] * c01 + a[0][2] * c02;
    if (!(det > 0.0f)) {
        return false;
    }
    float c11 = a[0][0] * a[2][2] - a[0][2] * a[2][0];
    float c12 = a[0][2] * a[1][0] - a[0][0] * a[1][2];
    float c22 = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    float inv = 1.0f / det;
    /* The adjugate of a symmetric matrix is symmetric: c10 = c01, c20 = c02, c21 = c12. */
    x->x = inv * (c00 * b.x + c01 * b.y + c02 * b.z);
    x->y = inv * (c01 * b.x + c11 * b.y + c12 * b.z);
    x->z = inv * (c02 * b.x + c12 * b.y + c22 * b.z);
    return true;
}

attitude_fit_t attitude_gauss_newton(const attitude_solver_t *solver,
                                     const attitude_measurement_t *measurement, quat_t start,
                                     uint32_t max_iterations)
{
    float wg2 = solver->gravity_weight * solver->gravity_weight;
    float ww2 = solver->wrist_weight * solver->wrist_weight;
    attitude_fit_t fit = {quat_normalise(start), 0.0f, {{0.0f}}, 0, false};
    residuals_t r = residuals(solver, measurement, fit.attitude);

    /* The wrist block of J^T W J depends only on w0': the same for every iteration. */
    float wrist_gram[3][3] = {{0.0f}};
    add_cross_gram(wrist_gram, measurement->wrist_upper_arm, 4.0f * ww2);

    while (fit.iterations < max_iterations) {
        float a[3][3];
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                a[i][j] = wrist_gram[i][j];
            }
        }
        add_cross_gram(a, r.predicted_gravity, 4.0f * wg2);
        float damping = solver->damping * (a[0][0] + a[1][1] + a[2][2]) * (1.0f / 3.0f);
        for (int i = 0; i < 3; i++) {
            a[i][i] += damping;
        }
        vec3_t gradient = vec3_sub(
            vec3_scale(vec3_cross(r.predicted_gravity, r.gravity_residual), 2.0f * wg2),
            vec3_scale(vec3_cross(measurement->wrist_upper_arm, r.wrist_residual), 2.0f * ww2));
        vec3_t step;
        if (!solve3(a, gradient, &step)) {
            break;
        }
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                fit.information[i][j] = a[i][j];
            }
        }
        /* v = -(J^T W J)^-1 J^T W r (eq 25). */
        quat_t increment = {1.0f, -step.x, -step.y, -step.z};
        fit.attitude = quat_normalise(quat_multiply(fit.attitude, increment));
        fit.iterations++;
        r = residuals(solver, measurement, fit.attitude);
        if (vec3_dot(step, step) < solver->step_tolerance * solver->step_tolerance) {
            fit.converged = true;
            break;
        }
    }
    fit.cost = weighted_cost(solver, &r);
    return fit;
}

attitude_fit_t attitude_global_fit(const attitude_solver_t *solver,
                                   const attitude_measurement_t *measurement,
                                   uint32_t max_iterations)
{
    static const quat_t starts[12] = {
        {1.0f, 0.0f, 0.0f, 0.0f},   {0.0f, 1.0f, 0.0f, 0.0f},   {0.0f, 0.0f, 1.0f, 0.0f},
        {0.0f, 0.0f, 0.0f, 1.0f},   {0.5f, 0.5f, 0.5f, 0.5f},   {0.5f, 0.5f, 0.5f, -0.5f},
        {0.5f, 0.5f, -0.5f, 0.5f},  {0.5f, 0.5f, -0.5f, -0.5f}, {0.5f, -0.5f, 0.5f, 0.5f},
        {0.5f, -0.5f, 0.5f, -0.5f}, {0.5f, -0.5f, -0.5f, 0.5f}, {0.5f, -0.5f, -0.5f, -0.5f},
    };
    attitude_fit_t best = attitude_gauss_newton(solver, measurement, starts[0], max_iterations);
    for (int i = 1; i < 12; i++) {
        attitude_fit_t fit = attitude_gauss_newton(solver, measurement, starts[i], max_iterations);
        if (fit.cost < best.cost) {
            best = fit;
        }
    }
    return best;
}
