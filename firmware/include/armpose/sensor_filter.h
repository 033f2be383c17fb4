/* Inversion of a sensor's first-order analog output filter, y' = (x - y) / tau.
 * Over one sample with the input held, y_k = a y_{k-1} + (1 - a) x_k with a = exp(-dt/tau),
 * so x_k = (y_k - a y_{k-1}) / (1 - a). The noise gain grows with tau / dt: the price of the
 * lag removed. */
#ifndef ARMPOSE_SENSOR_FILTER_H
#define ARMPOSE_SENSOR_FILTER_H

#include <stdbool.h>

#include "armpose/quaternion.h"

typedef struct {
    float time_constant_s; /* 0: disabled, the output is the input */
    float cached_dt_s;     /* dt of the cached coefficients */
    float decay;           /* a = exp(-dt/tau) */
    float gain;            /* 1 / (1 - a) */
    vec3_t previous;
    bool primed;
} sensor_filter_inverse_t;

/* corner_hz <= 0 disables the inversion. */
void sensor_filter_inverse_init(sensor_filter_inverse_t *filter, float corner_hz);
void sensor_filter_inverse_reset(sensor_filter_inverse_t *filter);
/* The filter's input estimated from its output; the first sample passes through. */
vec3_t sensor_filter_inverse_apply(sensor_filter_inverse_t *filter, vec3_t measured, float dt_s);

#endif
