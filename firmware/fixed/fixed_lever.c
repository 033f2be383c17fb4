#include "armpose/fixed/fixed_lever.h"

#include <math.h>

#define TWO_PI 6.28318530717958647692
/* sqrt(2) and 1/sqrt(2) in Q1.30, rounded. */
#define SQRT_2_Q30 1518500250
#define HALF_SQRT_2_Q30 759250125
/* The rate's largest magnitude in Q5.26, 32 sqrt(3) rad/s, rounded up. */
#define RATE_NORM_BOUND 55.5

void fx_angular_acceleration_init(fx_angular_acceleration_t *observer, float bandwidth_hz)
{
    observer->bandwidth = fx_from_double(TWO_PI * (double)bandwidth_hz, 20);
    observer->cached_dt = 0;
    observer->rate_gain = 0;
    observer->acceleration_gain = 0;
    fx_angular_acceleration_reset(observer);
}

void fx_angular_acceleration_reset(fx_angular_acceleration_t *observer)
{
    observer->rate = (fx_vec3_t){0, 0, 0};
    observer->acceleration = (fx_vec3_t){0, 0, 0};
    observer->primed = false;
}

/* The gains for a new sample period (dt > 0), only when dt changes. Below the cap
 * k_a = wn_dt^2 / dt is wn_dt wn, no division; at the cap (dt >= 2.25 ms at 50 Hz, a gap)
 * k_a = 1 / (2 dt) takes one 64-bit division. */
static void cache_gains(fx_angular_acceleration_t *observer, fx_time_t dt)
{
    observer->cached_dt = dt;
    /* Q11.20 * Q1.30, both below 2^31: within 2^62. */
    int64_t wn_dt = fx_round_shift((int64_t)observer->bandwidth * dt, 20);
    if (wn_dt >= HALF_SQRT_2_Q30) {
        observer->rate_gain = FX_ONE_UNIT;
        /* 2^49 / dt in Q20: dt >= 2^30 / (sqrt(2) wn), so at most wn / sqrt(2) < 2^30. */
        uint64_t d = (uint64_t)dt;
        observer->acceleration_gain = (int32_t)((((uint64_t)1 << 49) + d / 2) / d);
    } else {
        observer->rate_gain = (fx_unit_t)fx_round_shift(wn_dt * SQRT_2_Q30, FX_UNIT_FRAC);
        observer->acceleration_gain =
            (int32_t)fx_round_shift(wn_dt * observer->bandwidth, FX_UNIT_FRAC);
    }
}

static void update_axis(const fx_angular_acceleration_t *observer, int32_t *rate,
                        int32_t *acceleration, int32_t measured, bool usable, fx_time_t dt)
{
    if (!usable) {
        /* As the float build: no extrapolation through a saturation. */
        *acceleration = 0;
        return;
    }
    /* a dt: Q15.16 * Q1.30 >> 20 = Q5.26, the product within 2^62. The prediction is kept
     * in int64: a large acceleration carried over a gap predicts a rate far beyond the
     * format's (an impact's 300 rad/s^2 over 0.1 s: 30 rad/s more), which the correction
     * then takes back, as in float. */
    int64_t predicted = *rate + fx_round_shift((int64_t)*acceleration * dt, 20);
    /* Within 2^42.1. */
    int64_t innovation = (int64_t)measured - predicted;
    int64_t rate_step, acceleration_step;
    if (innovation < ((int64_t)1 << 32) && innovation > -((int64_t)1 << 32)) {
        /* Each gain below 2^30: the products within 2^62. k_w at the cap is exactly 1, so
         * the rate is then the measurement, bit for bit. */
        rate_step = fx_round_shift(innovation * observer->rate_gain, FX_UNIT_FRAC);
        /* Q5.26 * Q11.20 >> 30 = Q15.16. */
        acceleration_step = fx_round_shift(innovation * observer->acceleration_gain, 30);
    } else {
        /* Beyond 64 rad/s only after an acceleration near its format's rail: 12 bits
         * coarser (within 2^31), the products again within 2^62. */
        int64_t coarse = fx_round_shift(innovation, 12);
        rate_step = fx_round_shift(coarse * observer->rate_gain, FX_UNIT_FRAC - 12);
        acceleration_step = fx_round_shift(coarse * observer->acceleration_gain, 30 - 12);
    }
    *rate = fx_saturate(predicted + rate_step);
    *acceleration = fx_saturate(*acceleration + acceleration_step);
}

void fx_angular_acceleration_update(fx_angular_acceleration_t *observer, fx_vec3_t rate,
                                    const bool usable[3], fx_time_t dt)
{
    if (!observer->primed || !(dt > 0)) {
        observer->rate = rate;
        observer->acceleration = (fx_vec3_t){0, 0, 0};
        observer->primed = true;
        return;
    }
    if (dt != observer->cached_dt) {
        cache_gains(observer, dt);
    }
    fx_vec3_t *w = &observer->rate, *a = &observer->acceleration;
    update_axis(observer, &w->x, &a->x, rate.x, usable[0], dt);
    update_axis(observer, &w->y, &a->y, rate.y, usable[1], dt);
    update_axis(observer, &w->z, &a->z, rate.z, usable[2], dt);
}

void fx_lever_init(fx_lever_t *lever, double x_m, double y_m, double z_m)
{
    lever->lever =
        (fx_vec3_t){fx_from_double(x_m, FX_LENGTH_FRAC), fx_from_double(y_m, FX_LENGTH_FRAC),
                    fx_from_double(z_m, FX_LENGTH_FRAC)};
    const fx_vec3_t *p = &lever->lever;
    lever->active = p->x != 0 || p->y != 0 || p->z != 0;
    double length = sqrt(fx_to_double(p->x, FX_LENGTH_FRAC) * fx_to_double(p->x, FX_LENGTH_FRAC) +
                         fx_to_double(p->y, FX_LENGTH_FRAC) * fx_to_double(p->y, FX_LENGTH_FRAC) +
                         fx_to_double(p->z, FX_LENGTH_FRAC) * fx_to_double(p->z, FX_LENGTH_FRAC));
    /* The finest format in which any rate's |omega x p| <= 55.5 |p| stays within 2^30 (so
     * that omega x (omega x p) sums two products within 2^61); 17 to 52 keep both of
     * fx_lever_acceleration's shifts at least 1 and 0. A 4.6 cm lever gets Q28, the
     * largest lever a configuration can have (below 4.8 m) Q21. */
    int frac = 52;
    while (frac > 17 && RATE_NORM_BOUND * length * ldexp(1.0, frac) > ldexp(1.0, 30)) {
        frac--;
    }
    lever->cross_frac = frac;
}

void fx_lever_acceleration(const fx_lever_t *lever, fx_vec3_t rate, fx_vec3_t acceleration,
                           int64_t out[3])
{
    const int64_t px = lever->lever.x, py = lever->lever.y, pz = lever->lever.z;
    const int64_t wx = rate.x, wy = rate.y, wz = rate.z;
    const int64_t ax = acceleration.x, ay = acceleration.y, az = acceleration.z;
    /* omega x p at Q53 (|omega_i| <= 2^31, |p_i| < 2^30: each difference within 2^62),
     * rounded to cross_frac bits: within 2^30 by cross_frac's choice. */
    const int shift = 53 - lever->cross_frac;
    const int64_t cx = fx_round_shift(wy * pz - wz * py, shift);
    const int64_t cy = fx_round_shift(wz * px - wx * pz, shift);
    const int64_t cz = fx_round_shift(wx * py - wy * px, shift);
    /* omega x (omega x p) at Q(26 + cross_frac), brought to alpha x p's Q43 (Q15.16 times
     * Q4.27); each term within 2^62, their sum within 2^62 + 2^58 (cross_frac >= 21 for
     * any lever below 8 m). Then Q8.23, one rounding of the sum. */
    const int align = lever->cross_frac - 17;
    const int64_t centripetal[3] = {fx_round_shift(wy * cz - wz * cy, align),
                                    fx_round_shift(wz * cx - wx * cz, align),
                                    fx_round_shift(wx * cy - wy * cx, align)};
    out[0] = fx_round_shift(ay * pz - az * py + centripetal[0], 20);
    out[1] = fx_round_shift(az * px - ax * pz + centripetal[1], 20);
    out[2] = fx_round_shift(ax * py - ay * px + centripetal[2], 20);
}
