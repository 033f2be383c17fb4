#include "armpose/sensor_filter.h"

#include <math.h>

#define TWO_PI 6.28318530717958647692f

void sensor_filter_inverse_init(sensor_filter_inverse_t *filter, float corner_hz)
{
    filter->time_constant_s = corner_hz > 0.0f ? 1.0f / (TWO_PI * corner_hz) : 0.0f;
    filter->cached_dt_s = 0.0f;
    filter->decay = 0.0f;
    filter->gain = 1.0f;
    sensor_filter_inverse_reset(filter);
}

void sensor_filter_inverse_reset(sensor_filter_inverse_t *filter)
{
    filter->previous = (vec3_t){0.0f, 0.0f, 0.0f};
    filter->primed = false;
}

vec3_t sensor_filter_inverse_apply(sensor_filter_inverse_t *filter, vec3_t measured, float dt_s)
{
    if (filter->time_constant_s <= 0.0f) {
        return measured;
    }
    vec3_t previous = filter->previous;
    bool primed = filter->primed;
    filter->previous = measured;
    filter->primed = true;
    if (!primed || !(dt_s > 0.0f)) {
        return measured;
    }
    if (dt_s != filter->cached_dt_s) {
        /* exp only when the sample period changes, not every sample. */
        filter->cached_dt_s = dt_s;
        filter->decay = expf(-dt_s / filter->time_constant_s);
        filter->gain = 1.0f / (1.0f - filter->decay);
    }
    return vec3_scale(vec3_sub(measured, vec3_scale(previous, filter->decay)), filter->gain);
}
