/* Decimal text to double and back, for the session replay of both platforms: the session
 * reader they share (replay/session_stream.c) and the posture writers of the Linux host
 * (host_sim/posture_writer.c) and of the emulated Cortex-M4F (emu/emu_format.c) use this
 * one file, so the same session text gives the same doubles and the same posture text on
 * both.
 *
 * Portable C99 with no allocation, no static state, no stdio, no strtod or printf, no
 * locale and no fma: only integer arithmetic and IEEE binary64 `double` operations, which
 * every target rounds the same way (x86-64 SSE on the host, libgcc's soft-float on the
 * Cortex-M4F). The build must not contract a * b + c into a fused multiply-add (-std=c99
 * implies -ffp-contract=off with GCC): the tie check of the formatter relies on separately
 * rounded products.
 *
 * Parsing: the text of strtod in the C locale without its leading white space,
 *     [+-] ( digits [. [digits]] | . digits ) [ (e|E) [+-] digits ]
 *     [+-] 0x|0X ( hexdigits [. [hexdigits]] | . hexdigits ) [ (p|P) [+-] digits ]
 *     [+-] inf | infinity | nan | nan( [A-Za-z0-9_]* )        (any case)
 * with at most NUMBER_TEXT_DIGITS_MAX significant decimal digits (counted from the first
 * non-zero digit; leading zeros and exponent digits are not limited). The result is the
 * correctly rounded double, round to nearest, ties to even, as glibc's strtod gives it to
 * the last bit: beyond the range +-inf, below it a subnormal or a signed zero (no error: a
 * sensor value beyond the float range is as unusable as inf, and the caller rejects
 * non-finite values where they matter). nan keeps the sign written, not a payload. The
 * usual forms (up to 19 significant digits, a significand up to 2^53 and a power of ten up
 * to 10^22, like every %.9g the simulator writes) take one exact double operation; the
 * rest are settled by exact big-integer comparisons (at most about 1 KiB of stack).
 *
 * Formatting: number_text_format_fixed prints exactly what printf("%.*f") prints in the C
 * locale for every finite double (round half to even on the exact binary value, '-' kept on
 * negative zero and on negative values that round to zero), and "nan" for any non-finite
 * value, never digits. */
#ifndef ARMPOSE_NUMBER_TEXT_H
#define ARMPOSE_NUMBER_TEXT_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "armpose/check_result.h"

/* Most significant decimal digits a number may have. A longer significand is not a number
 * any writer produces (17 digits round-trip any double); the bound keeps the exact
 * conversion's big integers on the stack. */
#define NUMBER_TEXT_DIGITS_MAX 400u
/* Most decimals number_text_format_fixed prints; more are clamped to this. */
#define NUMBER_TEXT_DECIMALS_MAX 9u
/* Longest output of number_text_format_fixed: '-', the 309 integer digits of DBL_MAX, '.'
 * and 9 decimals. */
#define NUMBER_TEXT_FIXED_MAX 320u
/* Longest output of number_text_format_unsigned: UINT64_MAX. */
#define NUMBER_TEXT_UNSIGNED_MAX 20u

/* The longest number at the start of text[0, length) (no white space skipped, text need
 * not be NUL-terminated): returns how many characters it takes and sets *value, or returns
 * 0 and leaves *value alone when no number starts there. Like strtod's end pointer: "1e5x"
 * takes 3, "1e" takes 1, "infinit" takes 3, "0x" takes 1. */
size_t number_text_scan_double(const char *text, size_t length, double *value);

/* The whole of text[0, length) as a number (no surrounding blanks): true and *value set,
 * or false with *value untouched. */
ARMPOSE_CHECK_RESULT
bool number_text_parse_double(const char *text, size_t length, double *value);

/* value with `decimals` decimals (0..NUMBER_TEXT_DECIMALS_MAX, more are clamped) exactly as
 * printf("%.*f", decimals, value) prints it, "nan" for a non-finite value. Writes no
 * terminator; returns the length (<= NUMBER_TEXT_FIXED_MAX; at most 21 when the rounded
 * |value| * 10^decimals is below 10^19). */
size_t number_text_format_fixed(char *out, double value, unsigned decimals);

/* value in decimal, no terminator; returns the length (<= NUMBER_TEXT_UNSIGNED_MAX). */
size_t number_text_format_unsigned(char *out, uint64_t value);

/* 0-15 for a hex digit (either case), -1 for any other character. */
int number_text_hex_digit(char c);

#endif
