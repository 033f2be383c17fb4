/* The lever-arm compensation of two_point_gravity.h and angular_acceleration.h in fixed
 * point, for accelerometer points off the humeral axis: the angular-acceleration observer
 * (the same gains, the same hold of an unusable axis, the same restart rules) and the
 * dynamic part alpha x p + omega x (omega x p) at the lever p_r.
 *
 * Formats: the observer's rate is Q5.26 (the filter's), its acceleration Q15.16 rad/s^2.
 * The loop's gain from its input to the acceleration (the l1 norm of its impulse response,
 * computed for dt from 0.1 ms to 2 s) is at most 330 1/s at 50 Hz and 1,210 at 200 Hz, to
 * its rate at most 1.43: inputs within the rate limit (|omega| <= 20 rad/s) keep the
 * acceleration within 24,200 rad/s^2 at the largest bandwidth and the rate within 29 rad/s,
 * and at the 50 Hz default any Q5.26 input (below 32 rad/s) keeps the acceleration within
 * 10,600. Only inputs beyond the rate limit (through the filter inversion's overshoot) can
 * reach either format's rail, where they saturate. The LSB, 1.5e-5 rad/s^2, is below
 * float's own rounding of the observer (~1e-5 rad/s^2 per step: its rate's 2^-24 times
 * k_a). */
#ifndef ARMPOSE_FIXED_LEVER_H
#define ARMPOSE_FIXED_LEVER_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/fixed/fixed_point.h"

#define FX_ANGULAR_ACCEL_FRAC 16 /* Q15.16 rad/s^2 */

typedef struct {
    int32_t bandwidth;         /* wn = 2 pi f, Q11.20 rad/s (f <= 200 Hz: < 1257) */
    fx_time_t cached_dt;       /* the gains' dt; 0 before the first */
    fx_unit_t rate_gain;       /* k_w, Q1.30 */
    int32_t acceleration_gain; /* k_a, Q11.20 1/s, < 2^30 (k_a <= wn / sqrt(2)) */
    fx_vec3_t rate;            /* Q5.26 rad/s */
    fx_vec3_t acceleration;    /* Q15.16 rad/s^2 */
    bool primed;
} fx_angular_acceleration_t;

/* Configuration time; bandwidth_hz within the common rules' [1, 200]. */
void fx_angular_acceleration_init(fx_angular_acceleration_t *observer, float bandwidth_hz);
void fx_angular_acceleration_reset(fx_angular_acceleration_t *observer);
/* One gyro sample (bias removed), Q5.26, dt after the previous: as
 * angular_acceleration_update. */
void fx_angular_acceleration_update(fx_angular_acceleration_t *observer, fx_vec3_t rate,
                                    const bool usable[3], fx_time_t dt);

/* The lever p_r (Q4.27, board axes) and how finely omega x p is held for it. */
typedef struct {
    fx_vec3_t lever;
    int cross_frac; /* omega x p in Q(31 - cross_frac).cross_frac */
    bool active;    /* false: p_r rounds to zero, nothing to compensate */
} fx_lever_t;

/* From p_r in board axes, in metres (configuration time; |p_r| below 8 m, which the common
 * rules and the eq 5 weights' limit of 16 imply: |p_r| <= 32 * 0.15 m). */
void fx_lever_init(fx_lever_t *lever, double x_m, double y_m, double z_m);
/* alpha x p + omega x (omega x p) in Q8.23 m/s^2 per component, unsaturated (within 2^44:
 * the caller narrows it with the gravity it is taken from). rate Q5.26, acceleration Q15.16. */
void fx_lever_acceleration(const fx_lever_t *lever, fx_vec3_t rate, fx_vec3_t acceleration,
                           int64_t out[3]);

#endif
