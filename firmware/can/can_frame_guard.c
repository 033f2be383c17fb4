#include "can_frame_guard.h"

#include <stddef.h>

#include "can_crc8.h"

void can_reject_counters_clear(can_reject_counters_t *counters)
{
    for (size_t i = 0; i < CAN_REJECT_COUNT; i++) {
        counters->count[i] = 0;
    }
}

void can_reject_counters_add(can_reject_counters_t *counters, can_reject_t reason)
{
    if (reason <= CAN_REJECT_NONE || reason >= CAN_REJECT_COUNT) {
        return;
    }
    if (counters->count[reason] < UINT32_MAX) {
        counters->count[reason]++;
    }
}

uint32_t can_reject_counters_frames(const can_reject_counters_t *counters)
{
    uint32_t total = 0;
    for (size_t i = CAN_REJECT_NONE + 1; i < CAN_REJECT_COUNT; i++) {
        if (i == CAN_REJECT_ORPHAN_HALF) {
            continue;
        }
        uint32_t n = counters->count[i];
        total = (n > UINT32_MAX - total) ? UINT32_MAX : total + n;
    }
    return total;
}

const char *can_reject_name(can_reject_t reason)
{
    switch (reason) {
        case CAN_REJECT_NONE:
            return "none";
        case CAN_REJECT_UNKNOWN_ID:
            return "unknown_id";
        case CAN_REJECT_BAD_DLC:
            return "bad_dlc";
        case CAN_REJECT_BAD_CRC:
            return "bad_crc";
        case CAN_REJECT_COUNTER_REPEATED:
            return "counter_repeated";
        case CAN_REJECT_COUNTER_JUMP:
            return "counter_jump";
        case CAN_REJECT_OUT_OF_RANGE:
            return "out_of_range";
        case CAN_REJECT_ORPHAN_HALF:
            return "orphan_half";
        case CAN_REJECT_COUNT:
            break;
    }
    return "invalid";
}

uint8_t can_counter_next(uint8_t counter)
{
    return (uint8_t)((counter + 1u) & CAN_FRAME_COUNTER_MASK);
}

void can_frame_seal(hal_can_frame_t *frame)
{
    frame->data[CAN_FRAME_CRC_BYTE] = can_crc8_frame(frame->id, frame->data);
}

bool can_frame_crc_ok(const hal_can_frame_t *frame)
{
    return frame->data[CAN_FRAME_CRC_BYTE] == can_crc8_frame(frame->id, frame->data);
}

uint8_t can_frame_counter(const hal_can_frame_t *frame)
{
    return (uint8_t)(frame->data[CAN_FRAME_COUNTER_BYTE] & CAN_FRAME_COUNTER_MASK);
}

void can_counter_channel_init(can_counter_channel_t *channel, uint32_t id, uint8_t max_step)
{
    channel->id = id;
    if (max_step < 1u) {
        max_step = 1u;
    } else if (max_step > CAN_COUNTER_MODULUS - 1u) {
        max_step = (uint8_t)(CAN_COUNTER_MODULUS - 1u);
    }
    channel->max_step = max_step;
    channel->last_counter = 0;
    channel->synced = false;
}

void can_counter_channel_resync(can_counter_channel_t *channel)
{
    channel->synced = false;
}

can_reject_t can_frame_check(can_counter_channel_t *channel, const hal_can_frame_t *frame)
{
    /* An identifier above 11 bits would alias a standard one in the CRC. */
    if (frame->id > HAL_CAN_STANDARD_ID_MASK || frame->id != channel->id) {
        return CAN_REJECT_UNKNOWN_ID;
    }
    if (frame->dlc != CAN_FRAME_DLC) {
        return CAN_REJECT_BAD_DLC;
    }
    if (!can_frame_crc_ok(frame)) {
        return CAN_REJECT_BAD_CRC;
    }
    uint8_t counter = can_frame_counter(frame);
    if (!channel->synced) {
        channel->synced = true;
        channel->last_counter = counter;
        return CAN_REJECT_NONE;
    }
    /* Unsigned all the way: the modulo-16 difference without a negative intermediate. */
    uint8_t step =
        (uint8_t)((counter + CAN_COUNTER_MODULUS - channel->last_counter) & CAN_FRAME_COUNTER_MASK);
    if (step == 0u) {
        return CAN_REJECT_COUNTER_REPEATED;
    }
    channel->last_counter = counter;
    return step > channel->max_step ? CAN_REJECT_COUNTER_JUMP : CAN_REJECT_NONE;
}
