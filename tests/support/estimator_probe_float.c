#include "estimator_probe.h"

#include <math.h>

const float estimator_probe_unit_tolerance = 1e-6f;

quat_t estimator_probe_attitude(const estimator_t *estimator)
{
    return ekf_attitude(&estimator->ekf);
}

vec3_t estimator_probe_rate(const estimator_t *estimator)
{
    return ekf_rate(&estimator->ekf);
}

vec3_t estimator_probe_bias(const estimator_t *estimator)
{
    return ekf_bias(&estimator->ekf);
}

double estimator_probe_carried_time_s(const estimator_t *estimator)
{
    return (double)estimator->pending_dt_s;
}

double estimator_probe_filter_dt_s(const estimator_t *estimator)
{
    return (double)estimator->ekf.cached_dt_s;
}

void estimator_probe_forget_carried_time(estimator_t *estimator)
{
    estimator->pending_dt_s = 0.0f;
}

bool estimator_probe_break_attitude(estimator_t *estimator)
{
    estimator->ekf.x[EKF_QUAT + 1] = NAN;
    return true;
}

bool estimator_probe_break_bias(estimator_t *estimator)
{
    estimator->ekf.x[EKF_BIAS + 2] = INFINITY;
    return true;
}

long estimator_probe_clamped_results(void)
{
    return 0;
}
