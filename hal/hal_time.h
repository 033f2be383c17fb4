/* Monotonic time since hal_board_init, in microseconds. 64 bits: it does not wrap. */
#ifndef ARMPOSE_HAL_TIME_H
#define ARMPOSE_HAL_TIME_H

#include <stdint.h>

uint64_t hal_time_us(void);

#endif
