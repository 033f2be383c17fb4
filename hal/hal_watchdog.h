/* Independent watchdog: resets the board unless kicked within the timeout. It cannot be
 * stopped once started. */
#ifndef ARMPOSE_HAL_WATCHDOG_H
#define ARMPOSE_HAL_WATCHDOG_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/check_result.h"
#include "hal_status.h"

/* timeout_ms: 1..4000 (the STM32F4 IWDG at its coarsest prescaler reaches 32 s; the bound
 * keeps a useful resolution). */
ARMPOSE_CHECK_RESULT
hal_status_t hal_watchdog_start(uint32_t timeout_ms);
void hal_watchdog_kick(void);
/* Whether the last reset was the watchdog's. */
bool hal_watchdog_caused_reset(void);

#endif
