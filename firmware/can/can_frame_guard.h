/* End-to-end protection of armpose CAN frames: every frame is 8 bytes with a 4-bit alive
 * counter in bits 48..51 (byte 6, low nibble) and the CRC-8 of can_crc8.h in byte 7, for
 * every message of firmware/can/armpose.dbc (tests/python/test_can_codec.py holds the DBC
 * to that layout, so this layer needs no per-message knowledge).
 *
 * The sender seals a packed frame (CRC); the receiver keeps one counter channel per
 * identifier and checks identifier, length, CRC and counter, in that order, before any
 * signal is decoded. Every reject has a reason, and can_reject_counters_t counts them. */
#ifndef ARMPOSE_CAN_FRAME_GUARD_H
#define ARMPOSE_CAN_FRAME_GUARD_H

#include <stdbool.h>
#include <stdint.h>

#include "armpose/check_result.h"
#include "hal_can.h"

#define CAN_FRAME_DLC 8u
#define CAN_FRAME_COUNTER_BYTE 6u
#define CAN_FRAME_COUNTER_MASK 0x0fu
#define CAN_FRAME_CRC_BYTE 7u
#define CAN_COUNTER_MODULUS 16u

typedef enum {
    CAN_REJECT_NONE = 0,
    CAN_REJECT_UNKNOWN_ID, /* not an identifier this receiver takes, or not 11-bit */
    CAN_REJECT_BAD_DLC,
    CAN_REJECT_BAD_CRC,
    CAN_REJECT_COUNTER_REPEATED, /* same counter as the last accepted frame of the id */
    CAN_REJECT_COUNTER_JUMP,     /* moved back, or further than the channel allows */
    CAN_REJECT_OUT_OF_RANGE,     /* a signal outside its DBC range, or an impossible value */
    CAN_REJECT_ORPHAN_HALF,      /* a hand pose half whose partner never came */
    CAN_REJECT_COUNT
} can_reject_t;

/* Saturating, so that a long fault never wraps round to a small number. */
typedef struct {
    uint32_t count[CAN_REJECT_COUNT];
} can_reject_counters_t;

void can_reject_counters_clear(can_reject_counters_t *counters);
/* CAN_REJECT_NONE and values beyond the enum are ignored. */
void can_reject_counters_add(can_reject_counters_t *counters, can_reject_t reason);
/* Frames dropped on receipt: every reason but ORPHAN_HALF, whose frame had been accepted. */
uint32_t can_reject_counters_frames(const can_reject_counters_t *counters);
/* Short lower-case name ("bad_crc", ...); "invalid" beyond the enum. */
const char *can_reject_name(can_reject_t reason);

/* Transmit side. The counter a sender puts in its next frame. */
uint8_t can_counter_next(uint8_t counter);
/* Writes the CRC of frame->id and data[0..6] into data[7] of a packed 8-byte frame. */
void can_frame_seal(hal_can_frame_t *frame);
/* True when data[7] holds the CRC of the identifier and data[0..6]. */
bool can_frame_crc_ok(const hal_can_frame_t *frame);
uint8_t can_frame_counter(const hal_can_frame_t *frame);

/* Receive side: the counter history of one identifier. Accepted counter steps are
 * 1..max_step (modulo 16): a step of 0 is a repeat (a stuck or babbling sender, or a
 * duplicate), a larger step is a frame from the past or after more losses than the stream
 * tolerates. Either is rejected; a jump also resynchronises to the frame's counter so that
 * one stale frame or a restarted sender costs one frame, not a stream. The first frame
 * after init or resync is taken as it comes. */
typedef struct {
    uint32_t id;
    uint8_t max_step; /* 1..15 */
    uint8_t last_counter;
    bool synced;
} can_counter_channel_t;

/* max_step is limited to 1..15. */
void can_counter_channel_init(can_counter_channel_t *channel, uint32_t id, uint8_t max_step);
/* Take the next frame's counter as it comes (after a timeout, say). */
void can_counter_channel_resync(can_counter_channel_t *channel);
/* Identifier, DLC, CRC, then counter; the channel's history changes only for a frame that
 * passed the CRC. CAN_REJECT_NONE when the frame may be decoded. */
ARMPOSE_CHECK_RESULT
can_reject_t can_frame_check(can_counter_channel_t *channel, const hal_can_frame_t *frame);

#endif
