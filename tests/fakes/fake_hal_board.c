#include "fake_hal_board.h"

#include <string.h>

fake_board_t fake_board;

void fake_board_reset(void)
{
    memset(&fake_board, 0, sizeof fake_board);
    fake_board.tx_room = 3u;
}

void fake_board_receive(const hal_can_frame_t *frame)
{
    if (fake_board.rx_count < FAKE_CAN_QUEUE) {
        fake_board.rx[(fake_board.rx_head + fake_board.rx_count) % FAKE_CAN_QUEUE] = *frame;
        fake_board.rx_count++;
    } else {
        fake_board.can_status.rx_overruns++;
    }
}

hal_status_t hal_board_init(void)
{
    return fake_board.board_init_result;
}

void hal_board_idle(void)
{
    fake_board.idles++;
}

void hal_fault_led_set(bool on)
{
    fake_board.fault_led = on;
}

uint64_t hal_time_us(void)
{
    return fake_board.now_us;
}

hal_status_t hal_watchdog_start(uint32_t timeout_ms)
{
    if (timeout_ms < 1u || timeout_ms > 4000u) {
        return HAL_ERROR_ARGUMENT;
    }
    fake_board.watchdog_started = true;
    fake_board.watchdog_timeout_ms = timeout_ms;
    return HAL_OK;
}

void hal_watchdog_kick(void)
{
    fake_board.watchdog_kicks++;
}

bool hal_watchdog_caused_reset(void)
{
    return fake_board.watchdog_caused_reset;
}

hal_status_t hal_sampling_start(uint32_t frame_rate_hz, uint32_t oversample)
{
    if (frame_rate_hz == 0u || oversample < 1u || oversample > HAL_MAX_OVERSAMPLE) {
        return HAL_ERROR_ARGUMENT;
    }
    fake_board.sampling_started = true;
    fake_board.frame_rate_hz = frame_rate_hz;
    fake_board.oversample = oversample;
    return HAL_OK;
}

void hal_sampling_stop(void)
{
    fake_board.sampling_started = false;
}

bool hal_sampling_take(hal_adc_frame_t *frame)
{
    if (!fake_board.sampling_started || !fake_board.frame_pending) {
        return false;
    }
    *frame = fake_board.frame;
    fake_board.frame_pending = false;
    return true;
}

uint32_t hal_sampling_overruns(void)
{
    return 0u;
}

hal_status_t hal_can_start(uint32_t bitrate, const hal_can_filter_t *filters, uint32_t filter_count)
{
    if (filter_count < 1u || filter_count > HAL_CAN_MAX_FILTERS) {
        return HAL_ERROR_ARGUMENT;
    }
    fake_board.can_started = true;
    fake_board.can_bitrate = bitrate;
    memcpy(fake_board.can_filters, filters, filter_count * sizeof filters[0]);
    fake_board.can_filter_count = filter_count;
    return HAL_OK;
}

hal_status_t hal_can_transmit(const hal_can_frame_t *frame)
{
    if (fake_board.tx_room == 0u || fake_board.tx_count == FAKE_CAN_TX_LOG) {
        fake_board.can_status.tx_busy++;
        return HAL_ERROR_BUSY;
    }
    fake_board.tx_room--;
    fake_board.tx[fake_board.tx_count++] = *frame;
    return HAL_OK;
}

bool hal_can_receive(hal_can_frame_t *frame)
{
    if (fake_board.rx_count == 0u) {
        return false;
    }
    *frame = fake_board.rx[fake_board.rx_head];
    fake_board.rx_head = (fake_board.rx_head + 1u) % FAKE_CAN_QUEUE;
    fake_board.rx_count--;
    return true;
}

void hal_can_get_status(hal_can_status_t *status)
{
    *status = fake_board.can_status;
}
