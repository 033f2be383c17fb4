/* Board bring-up and idling. One implementation per platform, chosen at link time. */
#ifndef ARMPOSE_HAL_BOARD_H
#define ARMPOSE_HAL_BOARD_H

#include <stdbool.h>

#include "armpose/check_result.h"
#include "hal_status.h"

/* Clock tree and the peripherals' clocks and pins; before any other hal_* call. On the
 * STM32F405: 8 MHz HSE -> PLL -> 168 MHz SYSCLK, APB1 42 MHz, APB2 84 MHz. */
ARMPOSE_CHECK_RESULT
hal_status_t hal_board_init(void);
/* Wait for the next interrupt (the sampling chain's frame interrupt, at the latest); return
 * at once if one was taken since the last call, so that work which arrived just before the
 * call is not slept through. May return early: callers poll again. */
void hal_board_idle(void);
/* The fault LED: on while the application is in its fault state. */
void hal_fault_led_set(bool on);

#endif
