#include "armpose/angular_acceleration.h"

#include <math.h>

#define TWO_PI 6.28318530717958647692f
#define SQRT_2 1.41421356237309504880f

void angular_acceleration_init(angular_acceleration_t *observer, float bandwidth_hz)
{
    observer->bandwidth_rad_s = TWO_PI * bandwidth_hz;
    observer->gains_dt_s = 0.0f; /* none yet: the gains are computed for dt > 0 only */
    angular_acceleration_reset(observer);
}

void angular_acceleration_reset(angular_acceleration_t *observer)
{
    observer->rate_radps = (vec3_t){0.0f, 0.0f, 0.0f};
    observer->acceleration_radps2 = (vec3_t){0.0f, 0.0f, 0.0f};
    observer->primed = false;
}

static void update_axis(float *rate, float *acceleration, float measured, bool usable,
                        float rate_gain, float acceleration_gain, float dt_s)
{
    if (!usable) {
        /* Nothing measured: extrapolating the acceleration through a saturation would
         * grow the rate without bound; hold it instead, at rest acceleration. */
        *acceleration = 0.0f;
        return;
    }
    float predicted = *rate + *acceleration * dt_s;
    float innovation = measured - predicted;
    *rate = predicted + rate_gain * innovation;
    *acceleration += acceleration_gain * innovation;
}

void angular_acceleration_update(angular_acceleration_t *observer, vec3_t rate_radps,
                                 const bool usable[3], float dt_s)
{
    if (!observer->primed || !(dt_s > 0.0f)) {
        observer->rate_radps = rate_radps;
        observer->acceleration_radps2 = (vec3_t){0.0f, 0.0f, 0.0f};
        observer->primed = true;
        return;
    }
    if (dt_s != observer->gains_dt_s) {
        /* Past wn dt = 1/sqrt(2) (a sample interval of 2.3 ms at 50 Hz) the gains stop
         * growing: k_w = 1 and k_a dt = 1/2 keep the loop stable over any gap the estimator
         * carries. */
        float wn_dt = fminf(observer->bandwidth_rad_s * dt_s, 1.0f / SQRT_2);
        observer->rate_gain = SQRT_2 * wn_dt;
        observer->acceleration_gain = wn_dt * wn_dt / dt_s;
        observer->gains_dt_s = dt_s;
    }
    float rate_gain = observer->rate_gain;
    float acceleration_gain = observer->acceleration_gain;
    vec3_t *w = &observer->rate_radps, *a = &observer->acceleration_radps2;
    update_axis(&w->x, &a->x, rate_radps.x, usable[0], rate_gain, acceleration_gain, dt_s);
    update_axis(&w->y, &a->y, rate_radps.y, usable[1], rate_gain, acceleration_gain, dt_s);
    update_axis(&w->z, &a->z, rate_radps.z, usable[2], rate_gain, acceleration_gain, dt_s);
}
