#include "estimator_probe.h"

#include <math.h>

const float estimator_probe_unit_tolerance = 2e-6f;

static float from_q(int32_t raw, int frac)
{
    return ldexpf((float)raw, -frac);
}

quat_t estimator_probe_attitude(const estimator_t *estimator)
{
    const fx_quat_t q = estimator->fixed.ekf.q;
    return (quat_t){from_q(q.w, FX_UNIT_FRAC), from_q(q.x, FX_UNIT_FRAC), from_q(q.y, FX_UNIT_FRAC),
                    from_q(q.z, FX_UNIT_FRAC)};
}

static vec3_t rate_of(const fx_rate_t v[3])
{
    return (vec3_t){from_q(v[0], FX_RATE_FRAC), from_q(v[1], FX_RATE_FRAC),
                    from_q(v[2], FX_RATE_FRAC)};
}

vec3_t estimator_probe_rate(const estimator_t *estimator)
{
    return rate_of(estimator->fixed.ekf.rate);
}

vec3_t estimator_probe_bias(const estimator_t *estimator)
{
    return rate_of(estimator->fixed.ekf.bias);
}

double estimator_probe_carried_time_s(const estimator_t *estimator)
{
    return ldexp((double)estimator->fixed.pending_dt, -FX_TIME_FRAC);
}

double estimator_probe_filter_dt_s(const estimator_t *estimator)
{
    return ldexp((double)estimator->fixed.ekf.cached_dt, -FX_TIME_FRAC);
}

void estimator_probe_forget_carried_time(estimator_t *estimator)
{
    estimator->fixed.pending_dt = 0;
}

bool estimator_probe_break_attitude(estimator_t *estimator)
{
    (void)estimator;
    return false;
}

bool estimator_probe_break_bias(estimator_t *estimator)
{
    (void)estimator;
    return false;
}

long estimator_probe_clamped_results(void)
{
#ifdef FX_COUNT_SATURATIONS
    return (long)fx_saturations;
#else
    return -1; /* not counted: the Makefile's sanitized builds define FX_COUNT_SATURATIONS */
#endif
}
