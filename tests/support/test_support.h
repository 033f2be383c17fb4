/* Shared helpers for the cmocka suites: a seeded generator and float comparisons whose
 * failure messages say what differed. */
#ifndef ARMPOSE_TEST_SUPPORT_H
#define ARMPOSE_TEST_SUPPORT_H

#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>

#include <cmocka.h>

#include "armpose/quaternion.h"

typedef struct {
    uint64_t state;
} test_rng_t;

/* Uniform in [lo, hi). */
float test_uniform(test_rng_t *rng, float lo, float hi);
/* Uniformly distributed unit quaternion. */
quat_t test_random_quat(test_rng_t *rng);
vec3_t test_random_vec3(test_rng_t *rng, float lo, float hi);
/* A generator from any seed (0 included: the raw xorshift state 0 is a fixed point). */
test_rng_t test_rng_seeded(uint64_t seed);
/* Uniformly distributed unit vector. */
vec3_t test_random_unit_vec3(test_rng_t *rng);
/* [cos(angle/2), sin(angle/2) axis] for a unit axis, evaluated in double and rounded once:
 * a reference independent of quat_from_rotation_vector. */
quat_t test_quat_axis_angle(vec3_t axis, double angle);
/* The information J^T W J of a Gauss-Newton fit (attitude_gauss_newton.h) in double, for
 * gravity g^ in upper-arm axes and the wrist w0', with estimator_config_default's weights
 * (sigma_g 0.045 m/s^2, sigma_w 0.2 mm) and damping (1e-6), damped as the solver damps it. */
void test_fit_information_d(const double g[3], const double w0[3], double info[3][3]);
/* |v| evaluated in double. */
double test_norm_d(vec3_t v);

/* Quaternions in double, for the tests' reference computations. */
typedef struct {
    double w, x, y, z;
} quat_d;

quat_d quat_d_multiply(quat_d p, quat_d q);
/* q / |q|; the identity for a zero (or NaN) quaternion. */
quat_d quat_d_normalise(quat_d q);
/* [cos(|r|/2), sin(|r|/2) r/|r|]. */
quat_d quat_d_from_rotation_vector(const double r[3]);

void assert_near_impl(float actual, float expected, float tolerance, const char *what,
                      const char *file, int line);
/* |q - r| or |q + r| within tolerance per component (double cover). */
void assert_same_rotation_impl(quat_t actual, quat_t expected, float tolerance, const char *file,
                               int line);

/* Every component within tolerance, no sign folding. */
void assert_quat_near_impl(quat_t actual, quat_t expected, float tolerance, const char *what,
                           const char *file, int line);

#define assert_quat_near(actual, expected, tolerance) \
    assert_quat_near_impl((actual), (expected), (tolerance), #actual, __FILE__, __LINE__)
#define assert_near(actual, expected, tolerance) \
    assert_near_impl((actual), (expected), (tolerance), #actual, __FILE__, __LINE__)
#define assert_vec3_near(actual, expected, tolerance)                                \
    do {                                                                             \
        vec3_t a_ = (actual), e_ = (expected);                                       \
        assert_near_impl(a_.x, e_.x, (tolerance), #actual ".x", __FILE__, __LINE__); \
        assert_near_impl(a_.y, e_.y, (tolerance), #actual ".y", __FILE__, __LINE__); \
        assert_near_impl(a_.z, e_.z, (tolerance), #actual ".z", __FILE__, __LINE__); \
    } while (0)
#define assert_same_rotation(actual, expected, tolerance) \
    assert_same_rotation_impl((actual), (expected), (tolerance), __FILE__, __LINE__)

#endif
