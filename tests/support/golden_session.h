/* The golden-vector files of tests/golden/ (scripts/armpose/golden.py): a simulated
 * session's inputs and the float64 twin's outputs, one CSV row per sample. */
#ifndef ARMPOSE_GOLDEN_SESSION_H
#define ARMPOSE_GOLDEN_SESSION_H

#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>

#include "armpose/estimator_types.h"

#define GOLDEN_DIR TEST_SOURCE_DIR "/golden"

typedef struct {
    double t;
    estimator_sample_t sample; /* dt_s 0: the reader does not know the previous row */
    float theta[7];
    quat_t qs;
    vec3_t bias;
    uint32_t flags;
} golden_row_t;

/* Opens tests/golden/NAME past its header; fails the test when it cannot. */
FILE *golden_open(const char *name);
bool golden_read_row(FILE *f, golden_row_t *row);

/* How an estimator's outputs compare with the twin's over a whole file. */
typedef struct {
    int rows;
    int flag_mismatches;        /* rows whose status word differs from the twin's */
    double worst_joint_rms_rad; /* the worst joint's RMS difference */
    double worst_qs_rad;        /* the largest angle between the two Q_s */
} golden_score_t;

typedef uint32_t (*golden_step_t)(void *context, const estimator_sample_t *sample,
                                  estimator_output_t *out);

/* Replays tests/golden/NAME through step (dt from the rows' t, 0 on the first), scoring
 * each output against the twin's row; fails the test on a file of fewer than 1,000 rows. */
golden_score_t golden_replay(const char *name, golden_step_t step, void *context);

#endif
