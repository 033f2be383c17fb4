/* hal_watchdog.h on the host: virtual. The board would reset when the loop goes longer
 * than the timeout without a kick; here that is reported and counted against virtual time,
 * and the run goes on, so a replay shows where the board would have reset instead of
 * stopping there. */
#include <stdio.h>

#include "hal_time.h"
#include "hal_watchdog.h"
#include "host_hal.h"

static struct {
    bool started;
    uint32_t timeout_ms;
    uint64_t last_kick_us;
    uint32_t timeouts;
} wd;

hal_status_t hal_watchdog_start(uint32_t timeout_ms)
{
    if (timeout_ms < 1u || timeout_ms > 4000u) {
        return HAL_ERROR_ARGUMENT;
    }
    wd.started = true;
    wd.timeout_ms = timeout_ms;
    wd.last_kick_us = hal_time_us();
    return HAL_OK;
}

void hal_watchdog_kick(void)
{
    wd.last_kick_us = hal_time_us();
}

bool hal_watchdog_caused_reset(void)
{
    return false;
}

void host_watchdog_check(uint64_t now_us)
{
    if (!wd.started || now_us <= wd.last_kick_us) {
        return;
    }
    uint64_t lapse = now_us - wd.last_kick_us;
    if (lapse > (uint64_t)wd.timeout_ms * 1000u) {
        wd.timeouts++;
        fprintf(stderr,
                "armpose-sim: watchdog: no kick for %.3f s of virtual time (timeout "
                "%u ms) at t=%.6f s: the board would have reset\n",
                (double)lapse * 1e-6, (unsigned)wd.timeout_ms, (double)now_us * 1e-6);
        /* One report per lapse: count the next from here. */
        wd.last_kick_us = now_us;
    }
}

uint32_t host_watchdog_timeouts(void)
{
    return wd.timeouts;
}
