/* What the estimator.h suite (tests/test_estimator.c) needs to see inside an estimator_t,
 * for either arithmetic: the suite is built once per build (make test runs both), and the
 * Makefile links the probe of the build's arithmetic (estimator_probe_float.c or
 * estimator_probe_fixed.c). Values come out in SI units, as float. */
#ifndef ARMPOSE_ESTIMATOR_PROBE_H
#define ARMPOSE_ESTIMATOR_PROBE_H

#include <stdbool.h>

#include "armpose/estimator.h"

/* How far from unit length the output's Q_s may be after gyro-only steps: float rounding
 * (1e-6), or the fixed build's Q1.30 products and float conversion (2e-6). */
extern const float estimator_probe_unit_tolerance;

quat_t estimator_probe_attitude(const estimator_t *estimator); /* the filter's, board axes */
vec3_t estimator_probe_rate(const estimator_t *estimator);
vec3_t estimator_probe_bias(const estimator_t *estimator);
/* The time of rejected samples not yet given to the filter, and the filter's last step. */
double estimator_probe_carried_time_s(const estimator_t *estimator);
double estimator_probe_filter_dt_s(const estimator_t *estimator);
/* Clears the carried time: two states that differ in nothing else then compare equal. */
void estimator_probe_forget_carried_time(estimator_t *estimator);
/* Forces a filter state that is not a pose: the quaternion's (NaN), or the bias's
 * (infinite); false where the build's numbers cannot hold such a state: the fixed-point
 * filter's are always numbers, and it renormalises its quaternion in every predict and
 * update, so no state set here would reach its range check (fx_ekf_attitude_in_range,
 * tested in test_fixed_ekf.c). */
bool estimator_probe_break_attitude(estimator_t *estimator);
bool estimator_probe_break_bias(estimator_t *estimator);
/* The fixed-point results clamped so far (fixed_point.h counts them in the sanitized
 * builds, FX_COUNT_SATURATIONS; -1 in a fixed build without the count, which fails
 * test_no_result_was_clamped rather than passing it unmeasured); the float build has nothing
 * to clamp. */
long estimator_probe_clamped_results(void);

#endif
