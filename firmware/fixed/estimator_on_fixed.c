/* estimator.h's API over the fixed-point core, for the ARITH=fixed build: samples and
 * outputs cross the float boundary here, so that the board application, the host replay
 * and the tests run either arithmetic unchanged. A board without an FPU would feed
 * fx_estimator_update from its front end directly and skip both conversions. */
#include "armpose/estimator.h"

#ifndef ARMPOSE_ARITH_FIXED
#error "estimator_on_fixed.c belongs to the ARITH=fixed build (-DARMPOSE_ARITH_FIXED)"
#endif

#include <stddef.h>

estimator_error_t estimator_init(estimator_t *estimator, const estimator_config_t *config)
{
    if (estimator == NULL) {
        return ESTIMATOR_ERROR_NULL;
    }
    return fx_estimator_init(&estimator->fixed, config);
}

estimator_error_t estimator_validate(const estimator_config_t *config,
                                     estimator_config_fault_t *fault)
{
    return fx_estimator_config_check(config, fault);
}

void estimator_reset(estimator_t *estimator)
{
    fx_estimator_reset(&estimator->fixed);
}

uint32_t estimator_update(estimator_t *estimator, const estimator_sample_t *sample,
                          estimator_output_t *output)
{
    fx_estimator_sample_t fixed_sample;
    fx_estimator_output_t fixed_output;
    fx_estimator_sample_from_float(sample, &fixed_sample);
    uint32_t flags = fx_estimator_update(&estimator->fixed, &fixed_sample, &fixed_output);
    fx_estimator_output_to_float(&fixed_output, output);
    return flags;
}

bool estimator_started(const estimator_t *estimator)
{
    return estimator->fixed.started;
}
