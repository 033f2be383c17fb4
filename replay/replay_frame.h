/* A session row as an ADC frame, for the ADC mode of both replays (host_sim/armpose_sim.c
 * and emu/emu_replay.c, --adc): the frame time from the parsed t by exact integer
 * arithmetic, the count sums from their text, so that the host and the emulated target
 * build the same frame from the same row whatever their floating-point hardware or libm.
 *
 * Portable C99, no libm, no allocation, no state. */
#ifndef ARMPOSE_REPLAY_FRAME_H
#define ARMPOSE_REPLAY_FRAME_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "armpose/check_result.h"

/* Frame times are whole microseconds below 2^53: every one of them is also exact as a
 * double, so the posture's t and the frame's time never disagree by a rounding. */
#define REPLAY_FRAME_TIME_LIMIT_US (UINT64_C(1) << 53)

/* t_s (seconds) in microseconds, the exact value t_s * 10^6 rounded to nearest (halves
 * away from zero): true and *time_us set, or false (left alone) when t_s is negative, not
 * finite, or rounds to REPLAY_FRAME_TIME_LIMIT_US or more. -0 is 0. */
ARMPOSE_CHECK_RESULT
bool replay_frame_time_us(double t_s, uint64_t *time_us);

/* A count sum: text[0, length) (no surrounding blanks) is decimal digits only, of value
 * 0 .. 2^32 - 1 (leading zeros allowed): true and *count set, else false (left alone). A
 * count is an integer a writer prints as one; any other form ("1e3", "2048.0", "+5", "-0")
 * is refused rather than read by value, since a double would silently turn
 * "2048.0000000000001" or "1e-400" into a whole number. */
ARMPOSE_CHECK_RESULT
bool replay_frame_count(const char *text, size_t length, uint32_t *count);

#endif
