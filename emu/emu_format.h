/* Posture CSV rows for the emulated target, in exactly the host's format
 * (host_sim/posture_writer.h): fixed point, t with 6 decimals, every other value with 9,
 * the text printf("%.*f") gives (round half to even on the exact binary value, '-' kept on
 * negative zero), non-finite values as `nan`.
 *
 * The digits come from replay/number_text, the formatter the host's writer uses too, so
 * both print the same text for the same value. What is the target's own is the range: the
 * row is built in a fixed buffer on the stack (EMU_ROW_MAX), so a value whose rounded
 * |value| * 10^decimals is 9e18 or more (|value| >= 9e9, t >= 9e12 s: nothing the
 * estimator produces) is refused, and the replay stops with an error, instead of being
 * printed; the host prints such values in full. */
#ifndef ARMPOSE_EMU_FORMAT_H
#define ARMPOSE_EMU_FORMAT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "armpose/estimator.h"

#define EMU_POSTURE_HEADER                               \
    "t,qs0,qs1,qs2,qs3,qe0,qe1,qe2,qe3,qw0,qw1,qw2,qw3," \
    "theta1,theta2,theta3,theta4,theta5,theta6,theta7,bias_x,bias_y,bias_z,flags\n"

#define EMU_TIME_DECIMALS 6u
#define EMU_VALUE_DECIMALS 9u
/* A value in range: sign, 19 digits, point (21), with room to spare. */
#define EMU_FIELD_MAX 32u
#define EMU_ROW_MAX (24u * (EMU_FIELD_MAX + 1u) + 16u)

/* number_text_format_fixed within the target's range: value with `decimals` (0..9)
 * decimals as printf("%.*f") prints it, "nan" for a non-finite value; no terminator.
 * Returns the length (<= 21), or 0 if the value is beyond the range
 * (|value| * 10^decimals >= 9e18). */
size_t emu_format_value(char *out, double value, unsigned decimals);
/* One posture row with its newline (<= EMU_ROW_MAX bytes, no terminator), or 0 if a value
 * is beyond the range. Adds the number of non-finite values to *nonfinite. */
size_t emu_format_row(char *out, double t, const estimator_output_t *output, uint32_t *nonfinite);

#endif
