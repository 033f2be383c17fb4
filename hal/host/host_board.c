/* hal_board.h on the host. Idle: in live mode wait on the CAN socket until a frame comes in
 * or the next ADC frame may be due by the pacing's silence rule; in log mode everything is
 * due at once and idling would only slow the replay. */
#include <stdio.h>

#include "hal_board.h"
#include "hal_time.h"
#include "host_hal.h"

static struct {
    bool quiet;
    bool live;
    bool led;
} board;

void host_board_configure(bool quiet, bool live)
{
    board.quiet = quiet;
    board.live = live;
}

bool host_board_fault_led(void)
{
    return board.led;
}

hal_status_t hal_board_init(void)
{
    return HAL_OK;
}

void hal_board_idle(void)
{
    if (board.live) {
        host_can_wait(host_sampling_wait_us(), true);
    }
}

void hal_fault_led_set(bool on)
{
    if (on != board.led && !board.quiet) {
        fprintf(stderr, "armpose-sim: fault LED %s (t=%.6f s)\n", on ? "on" : "off",
                (double)hal_time_us() * 1e-6);
    }
    board.led = on;
}
