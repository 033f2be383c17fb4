/* Posture CSV rows for the emulated target, in exactly the host's format
 * (host_sim/posture_writer.h): fixed point, t with 6 decimals, every other value with 9,
 * the text printf("%.*f") gives (round half to even on the exact binary value, '-' kept on
 * negative zero), non-finite values as `nan`.
 *
 * Why not link host_sim/posture_writer.c: its formatter is C99, but its fallback for
 * values beyond 2^63 / 10^decimals is snprintf (newlib's printf with floating point, which
 * allocates through _dtoa), its tie check calls fma (newlib's is not exact on this target),
 * and the writer around it is FILE and malloc. This is the same algorithm without those:
 * the tie check uses an exact two-product instead of fma, and a value beyond the range
 * (|value| >= 9e9, t >= 9e12 s: nothing the estimator produces) is refused instead of
 * being printed. */
#ifndef ARMPOSE_EMU_FORMAT_H
#define ARMPOSE_EMU_FORMAT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "estimator.h"

#define EMU_POSTURE_HEADER                                                                 \
    "t,qs0,qs1,qs2,qs3,qe0,qe1,qe2,qe3,qw0,qw1,qw2,qw3,"                                 \
    "theta1,theta2,theta3,theta4,theta5,theta6,theta7,bias_x,bias_y,bias_z,flags\n"

#define EMU_TIME_DECIMALS 6u
#define EMU_VALUE_DECIMALS 9u
/* Sign, 19 digits, point, 9 decimals. */
#define EMU_FIELD_MAX 32u
#define EMU_ROW_MAX (24u * (EMU_FIELD_MAX + 1u) + 16u)

/* value with `decimals` (0..9) decimals as printf("%.*f") prints it, "nan" for a
 * non-finite value; no terminator. Returns the length, or 0 if the value is beyond the
 * range (|value| * 10^decimals >= 9e18). */
size_t emu_format_fixed(char *out, double value, unsigned decimals);
size_t emu_format_unsigned(char *out, uint64_t value);
/* One posture row with its newline (<= EMU_ROW_MAX bytes, no terminator), or 0 if a value
 * is beyond the range. Adds the number of non-finite values to *nonfinite. */
size_t emu_format_row(char *out, double t, const estimator_output_t *output,
                      uint32_t *nonfinite);

#endif
