/* The sensor sampling chain: a timer triggers a scan of the ADC channels `oversample` times
 * per frame period; the conversions of one period are summed per channel into a frame.
 *
 * Frames complete in the background (DMA and an interrupt on the board). The application
 * takes the newest one when it is ready; a frame that completed while the previous one was
 * still untaken is lost and counted, never queued, so the loop always works on the present. */
#ifndef ARMPOSE_HAL_SAMPLING_H
#define ARMPOSE_HAL_SAMPLING_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/check_result.h"
#include "hal_status.h"

#define HAL_ADC_CHANNELS 14u /* in scan order: the front end's channel map applies */
#define HAL_MAX_OVERSAMPLE 64u

typedef struct {
    uint32_t sums[HAL_ADC_CHANNELS]; /* sum of `oversample` 12-bit conversions each */
    uint32_t sequence;               /* frames completed since start, this one included */
    uint64_t time_us;                /* hal_time_us() when the frame completed */
} hal_adc_frame_t;

/* frame_rate_hz: 1000 on the board; oversample 1..HAL_MAX_OVERSAMPLE. A platform refuses
 * (HAL_ERROR_ARGUMENT) a pair its trigger timer cannot hit exactly: on the STM32F405 the
 * trigger period is 84 MHz / (rate x oversample), so at 1 kHz oversample must divide 84,000
 * (4 and 8 do; 64 does not). */
ARMPOSE_CHECK_RESULT
hal_status_t hal_sampling_start(uint32_t frame_rate_hz, uint32_t oversample);
void hal_sampling_stop(void);
/* The newest completed frame if it was not taken before: true and *frame filled. */
ARMPOSE_CHECK_RESULT
bool hal_sampling_take(hal_adc_frame_t *frame);
/* Frames completed but never taken, since start. */
uint32_t hal_sampling_overruns(void);

#endif
