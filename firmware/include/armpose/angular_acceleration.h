/* Angular acceleration of the board from its gyros, for the lever arm of accelerometer points
 * off the humeral axis (two_point_gravity.h): the tangential term alpha x p is the larger
 * part of their dynamic acceleration in a brisk reach (30 rad/s^2 at 4 cm: 1.2 m/s^2).
 *
 * A differenced gyro is white noise times 2/dt (7 rad/s^2 at 1 kHz); a low-passed difference
 * lags. Per axis this is the steady-state Kalman filter of a rate driven by white angular
 * jerk, as a second-order observer of bandwidth wn: predict w += a dt, then correct by the
 * innovation e = measured - w with w += k_w e, a += k_a e, where k_w = sqrt(2) wn dt and
 * k_a = wn^2 dt (critically damped in continuous time; the discrete loop is stable for k_w
 * in (0, 2), k_a dt in (0, 4 - 2 k_w)). At 50 Hz and 1 kHz: k_w 0.44, k_a dt 0.099. */
#ifndef ARMPOSE_ANGULAR_ACCELERATION_H
#define ARMPOSE_ANGULAR_ACCELERATION_H

#include <stdbool.h>

#include "armpose/quaternion.h"

typedef struct {
    float bandwidth_rad_s;
    /* The gains of the last dt: the sample interval rarely changes, so they are computed
     * again only when it does. */
    float gains_dt_s;
    float rate_gain;
    float acceleration_gain;
    vec3_t rate_radps;
    vec3_t acceleration_radps2;
    bool primed;
} angular_acceleration_t;

void angular_acceleration_init(angular_acceleration_t *observer, float bandwidth_hz);
/* Forget the motion: the next measurement starts it again at rest acceleration. */
void angular_acceleration_reset(angular_acceleration_t *observer);
/* One gyro sample (bias removed) dt after the previous: an axis not usable holds its rate
 * with zero acceleration. The first sample after a reset (or one without a positive dt)
 * sets the rate and leaves the acceleration at zero. */
void angular_acceleration_update(angular_acceleration_t *observer, vec3_t rate_radps,
                                 const bool usable[3], float dt_s);

#endif
