/* armpose-emu, the program every replay image of the emulated targets runs (the Cortex-M4F's
 * plain, profiling and board bench images, and the Cortex-M3's): the emulated counterpart of
 * host_sim/armpose_sim.c, fed from the host through semihosting.
 *
 *   armpose-emu --input SESSION.csv --output POSTURE.csv [--bench] [--quiet]
 *   armpose-emu --adc --input SESSION.csv --output POSTURE.csv [--quiet]
 *   armpose-emu --adc --input SESSION.csv --output POSTURE.csv --bench [--quiet]
 *       (the board bench image, armpose-emu-board.elf, only)
 *   armpose-emu --format-check VALUES.txt OUT.txt
 *   armpose-emu --calibrate
 *   armpose-emu --fault-test
 *
 * The arguments come from -semihosting-config arg=...,arg=...; paths are relative to the
 * emulator's working directory and may not contain spaces. The posture file is written in
 * exactly armpose-sim's format, to OUTPUT.tmp first and renamed on success.
 *
 * --input alone replays the session's SI columns through the estimator (emu_step_replay.h).
 * --adc is armpose-sim's ADC mode: the board application (firmware/app/app.h) with its
 * default settings on the session's raw adc_* columns, row by row through
 * replay/app_replay.c, the code the host links for the same mode; the summary is the host's
 * text without its timing. --bench prints the image's `name: value unit` figures: the
 * estimator step's, or with --adc the board frame's where the image carries that bench.
 *
 * --calibrate prints the counter check (a loop of known length timed by the instruction
 * counter and SysTick); --fault-test reads unmapped memory, for the test that a fault ends
 * the emulation with status 3.
 *
 * --format-check reads one double per line as a C99 hex float (%a, Python's float.hex(),
 * exact) through the session reader's parser and writes "<%.9f>,<%.6f>" per line with the
 * posture formatter ("range" beyond the target's range), for the formatter's test.
 *
 * Exit status: 0 success; 1 data or I/O error (FILE:LINE: message on stderr); 2 usage;
 * 3 fault (emu_platform.c); 4 the instruction counter does not count instructions (QEMU
 * without -icount shift=0), only with --bench or --calibrate. */
#ifndef ARMPOSE_EMU_REPLAY_H
#define ARMPOSE_EMU_REPLAY_H

#include <stdbool.h>
#include <stdint.h>

#include "app_replay.h"
#include "armpose/estimator.h"
#include "session_sample.h"
#include "session_stream.h"

enum {
    EMU_EXIT_OK = 0,
    EMU_EXIT_DATA = 1,
    EMU_EXIT_USAGE = 2,
    EMU_EXIT_COUNTER = 4
};

#define EMU_OUTPUT_BUFFER 2048u

/* The posture file, buffered: semihosting calls are slow. */
typedef struct {
    int32_t handle;
    char buffer[EMU_OUTPUT_BUFFER];
    uint32_t used;
    bool failed;
} emu_output_t;

typedef struct {
    uint32_t samples;
    uint32_t rejected;
    uint32_t gyro_only;
    uint32_t restarts;
} emu_replay_counts_t;

/* One row of the ADC mode: the application's step on the row into *result; false (reported)
 * to end the replay with status 1. */
typedef bool (*emu_adc_row_t)(const session_stream_t *session, app_replay_t *app,
                              const session_values_t *row, app_step_result_t *result);

/* What an image adds to the program: its linked main passes one of these. */
typedef struct {
    session_mode_t si_mode; /* the columns the SI replay reads */
    /* Every row through the estimator, posture rows written; the step measured. */
    int (*replay_si)(session_stream_t *session, estimator_t *estimator, emu_output_t *out,
                     emu_replay_counts_t *counts);
    void (*print_si_bench)(void);
    /* --adc --bench (the board frame bench): set up once the counter runs, then every row,
     * then the figures; adc_bench_row NULL where the image has none. */
    void (*start_adc_bench)(void);
    emu_adc_row_t adc_bench_row;
    void (*print_adc_bench)(void);
} emu_replay_image_t;

int emu_replay_main(const emu_replay_image_t *image);

/* "armpose-emu: a b c" on stderr (b and c may be NULL). */
void emu_replay_error(const char *a, const char *b, const char *c);

typedef enum {
    EMU_ROW_WRITTEN,
    EMU_ROW_OUTPUT_FAILED, /* the output reported its own error: stop, then drain */
    EMU_ROW_RANGE_ERROR    /* reported here */
} emu_row_write_t;

emu_row_write_t emu_replay_write_row(const session_stream_t *session, emu_output_t *out, double t,
                                     const estimator_output_t *posture, uint32_t *nonfinite);
/* After the last row (or a failed one): the reader's error, the output's, the warning. */
int emu_replay_finish(const session_stream_t *session, session_status_t status, emu_output_t *out,
                      uint32_t nonfinite);

#endif
