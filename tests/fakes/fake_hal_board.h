/* hal_board.h, hal_time.h, hal_watchdog.h, hal_sampling.h and hal_can.h as plain state a
 * test sets and inspects: the rest of a board for tests of the application loop. */
#ifndef ARMPOSE_FAKE_HAL_BOARD_H
#define ARMPOSE_FAKE_HAL_BOARD_H

#include <stdbool.h>
#include <stdint.h>

#include "hal_board.h"
#include "hal_can.h"
#include "hal_sampling.h"
#include "hal_time.h"
#include "hal_watchdog.h"

#define FAKE_CAN_QUEUE 64u
#define FAKE_CAN_TX_LOG 4096u /* every frame a test sends; beyond, transmit refuses */

typedef struct {
    /* board, time, watchdog */
    hal_status_t board_init_result;
    uint32_t idles;
    bool fault_led;
    uint64_t now_us;
    bool watchdog_started;
    uint32_t watchdog_timeout_ms;
    uint32_t watchdog_kicks;
    bool watchdog_caused_reset;
    /* sampling: the frame hal_sampling_take hands out next, if pending */
    bool sampling_started;
    uint32_t frame_rate_hz;
    uint32_t oversample;
    bool frame_pending;
    hal_adc_frame_t frame;
    /* CAN: frames waiting to be received, frames transmitted */
    bool can_started;
    uint32_t can_bitrate;
    hal_can_filter_t can_filters[HAL_CAN_MAX_FILTERS];
    uint32_t can_filter_count;
    hal_can_frame_t rx[FAKE_CAN_QUEUE];
    uint32_t rx_head;
    uint32_t rx_count;
    hal_can_frame_t tx[FAKE_CAN_TX_LOG];
    uint32_t tx_count;
    uint32_t tx_room; /* mailboxes free: transmit refuses when 0 */
    hal_can_status_t can_status;
} fake_board_t;

extern fake_board_t fake_board;

/* A fresh board: everything stopped, 3 mailboxes free, time 0. */
void fake_board_reset(void);
/* Queue a received frame (as if it passed the filters). */
void fake_board_receive(const hal_can_frame_t *frame);

#endif
