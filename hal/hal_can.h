/* CAN controller: classic CAN, 11-bit identifiers. Transmit and receive never wait. */
#ifndef ARMPOSE_HAL_CAN_H
#define ARMPOSE_HAL_CAN_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/check_result.h"
#include "hal_status.h"

#define HAL_CAN_MAX_DLC 8u
#define HAL_CAN_MAX_FILTERS 14u /* bxCAN1's share of the 28 filter banks */
#define HAL_CAN_STANDARD_ID_MASK 0x7ffu

typedef struct {
    uint32_t id; /* 11-bit standard identifier */
    uint8_t dlc; /* 0..8 */
    uint8_t data[HAL_CAN_MAX_DLC];
} hal_can_frame_t;

/* A frame is accepted when (frame.id & mask) == (id & mask) for some filter. */
typedef struct {
    uint32_t id;
    uint32_t mask;
} hal_can_filter_t;

typedef struct {
    uint32_t rx_overruns; /* frames the controller dropped: receive FIFO full */
    uint32_t tx_busy;     /* transmit calls refused: every mailbox full */
    uint32_t bus_off_events;
    uint8_t tx_error_count; /* the controller's TEC and REC */
    uint8_t rx_error_count;
    bool error_passive;
    bool bus_off; /* recovers by itself after 128 x 11 recessive bits */
} hal_can_status_t;

/* bitrate in bit/s (1,000,000 on the board); 1..HAL_CAN_MAX_FILTERS filters, ids and masks
 * within 11 bits. Frames passing no filter are never received. */
ARMPOSE_CHECK_RESULT
hal_status_t hal_can_start(uint32_t bitrate, const hal_can_filter_t *filters,
                           uint32_t filter_count);
/* Queue a frame: HAL_ERROR_BUSY (counted in tx_busy) when every mailbox is full. */
ARMPOSE_CHECK_RESULT
hal_status_t hal_can_transmit(const hal_can_frame_t *frame);
/* The oldest received frame: true and *frame filled, false when none is waiting. */
ARMPOSE_CHECK_RESULT
bool hal_can_receive(hal_can_frame_t *frame);
void hal_can_get_status(hal_can_status_t *status);

#endif
