/* hal_time.h on the host: virtual time, set by the sampling backend as frames are
 * released (host_hal.h), so that a run's output does not depend on how fast it runs. */
#define _POSIX_C_SOURCE 200809L

#include <time.h>

#include "hal_time.h"
#include "host_hal.h"

static uint64_t now_us;

void host_clock_set(uint64_t time_us)
{
    if (time_us > now_us) {
        now_us = time_us;
    }
}

uint64_t hal_time_us(void)
{
    return now_us;
}

uint64_t host_real_us(void)
{
    struct timespec ts;
    if (clock_gettime(CLOCK_MONOTONIC, &ts) != 0) {
        return 0u;
    }
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}
