/* Worst-case CAN bus budget of the armpose protocol, as scripts/armpose/busload.py computes
 * it from firmware/can/armpose.dbc (tests/python/test_busload.py holds the two equal).
 *
 * Every frame is 8 bytes: 135 bits with worst-case bit stuffing and interframe space
 * (Davis et al. 2007, eq. 2). The load limit leaves half the bus to error frames,
 * retransmissions and arbitration delays of the 1 ms hand pose. The configuration must
 * refuse a posture or status rate for which CAN_BUS_LOAD_BITS_PER_S exceeds
 * CAN_BUS_BUDGET_BITS_PER_S; at the default status rate that is any posture rate above
 * CAN_MAX_POSTURE_RATE_HZ. */
#ifndef ARMPOSE_CAN_BUS_BUDGET_H
#define ARMPOSE_CAN_BUS_BUDGET_H

#define CAN_BUS_BITRATE_BPS 1000000u
#define CAN_BUS_FRAME_BITS_WORST 135u
#define CAN_BUS_LOAD_LIMIT_PERCENT 50u
#define CAN_BUS_BUDGET_BITS_PER_S (CAN_BUS_BITRATE_BPS / 100u * CAN_BUS_LOAD_LIMIT_PERCENT)

/* Frames the board's rates do not govern: both hand pose halves at 1 kHz, the
 * configuration request and response at their least interval of 10 ms, and the two
 * calibration messages at theirs of 100 ms. */
#define CAN_BUS_FIXED_FRAMES_PER_S 2220u
#define CAN_BUS_POSTURE_FRAMES 5u /* per posture sample */
#define CAN_BUS_STATUS_FRAMES 3u  /* per status cycle */
#define CAN_BUS_DEFAULT_STATUS_RATE_HZ 10u
#define CAN_BUS_DEFAULT_POSTURE_RATE_HZ 100u

/* Worst-case bits per second at whole rates in Hz (unsigned arithmetic; rates up to a few
 * kHz stay far from overflow). */
#define CAN_BUS_LOAD_BITS_PER_S(posture_hz, status_hz)                     \
    ((CAN_BUS_FIXED_FRAMES_PER_S + CAN_BUS_POSTURE_FRAMES * (posture_hz) + \
      CAN_BUS_STATUS_FRAMES * (status_hz)) *                               \
     CAN_BUS_FRAME_BITS_WORST)

/* The largest posture rate within the budget at the default status rate. */
#define CAN_MAX_POSTURE_RATE_HZ 290u

#endif
