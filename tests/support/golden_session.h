/* The golden-vector files of tests/golden/ (scripts/armpose/golden.py): a simulated
 * session's inputs and the float64 twin's outputs, one CSV row per sample. */
#ifndef ARMPOSE_GOLDEN_SESSION_H
#define ARMPOSE_GOLDEN_SESSION_H

#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>

#include "estimator_types.h"

#define GOLDEN_DIR TEST_SOURCE_DIR "/golden"

typedef struct {
    double t;
    estimator_sample_t sample;    /* dt_s 0: the reader does not know the previous row */
    float theta[7];
    quat_t qs;
    vec3_t bias;
    uint32_t flags;
} golden_row_t;

/* Opens tests/golden/NAME past its header; fails the test when it cannot. */
FILE *golden_open(const char *name);
bool golden_read_row(FILE *f, golden_row_t *row);

#endif
