/* Writer of the posture CSV (docs/host-simulator.md): one header row, then one row per sample.
 *
 * Number format: fixed point, t with 6 decimals (microseconds), everything else with 9.
 * A float has about 7 significant digits, so 9 decimals keep every output value to within
 * 5e-10 of the float the estimator produced, and the text is exactly what printf("%.9f")
 * would give for every finite value, however large (round half to even on the exact binary
 * value, '-' kept on negative zero): replay/number_text's formatter, which the emulated
 * target's writer uses too. printf itself is not used per value: 24 conversions per row at
 * 250k rows/s is most of the time budget. Non-finite values (the estimator never outputs
 * them) are written as `nan`, never as digits, and counted so the caller can warn. */
#ifndef ARMPOSE_POSTURE_WRITER_H
#define ARMPOSE_POSTURE_WRITER_H

#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>

#include "armpose/estimator.h"
#include "number_text.h"

#define POSTURE_HEADER                                   \
    "t,qs0,qs1,qs2,qs3,qe0,qe1,qe2,qe3,qw0,qw1,qw2,qw3," \
    "theta1,theta2,theta3,theta4,theta5,theta6,theta7,bias_x,bias_y,bias_z,flags\n"

#define POSTURE_TIME_DECIMALS 6u
#define POSTURE_VALUE_DECIMALS 9u
/* Longest number: a double near DBL_MAX printed in full (309 digits), sign, point, 9
 * decimals. Values that large never come out of the estimator, but the row must not
 * overflow its buffer if one does. */
#define POSTURE_FIELD_MAX NUMBER_TEXT_FIXED_MAX
/* 23 numbers, flags, separators and newline. */
#define POSTURE_ROW_MAX (24u * POSTURE_FIELD_MAX + 16u)

typedef struct {
    FILE *file; /* not owned */
    char *buffer;
    size_t used;
    size_t capacity;
    bool failed;
    int error_number; /* errno of the first failure (EIO when unknown) */
    unsigned long rows;
    unsigned long nonfinite_values;
} posture_writer_t;

/* Queues the header. false on allocation failure (error_number set); close in every case. */
bool posture_writer_open(posture_writer_t *writer, FILE *file);
/* Formats one row; false once a write has failed (the first error is kept). */
bool posture_writer_write(posture_writer_t *writer, double t, const estimator_output_t *output);
/* Writes out everything queued and fflushes the FILE; false on any error so far. */
bool posture_writer_flush(posture_writer_t *writer);
/* Frees the buffer without writing; does not close the FILE. */
void posture_writer_close(posture_writer_t *writer);

/* One row with its newline (<= POSTURE_ROW_MAX bytes, no terminator); adds the number of
 * non-finite values written as nan to *nonfinite when that is not NULL. */
size_t posture_format_row(char *out, double t, const estimator_output_t *output,
                          unsigned long *nonfinite);

#endif
