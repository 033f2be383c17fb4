/* armpose-emu: the estimator on the emulated Cortex-M4F (QEMU netduinoplus2; mk/m3.mk builds
 * it for the Cortex-M3 of the mps2-an385 too, emu/m3/), fed from the
 * host through semihosting. The emulated counterpart of host_sim/armpose_sim.c:
 *
 *   armpose-emu --input SESSION.csv --output POSTURE.csv [--bench] [--quiet]
 *   armpose-emu --adc --input SESSION.csv --output POSTURE.csv [--quiet]
 *   armpose-emu --adc --input SESSION.csv --output POSTURE.csv --bench [--quiet]
 *       (the board bench image, armpose-emu-board.elf, only)
 *   armpose-emu --format-check VALUES.txt OUT.txt
 *   armpose-emu --calibrate
 *   armpose-emu --fault-test
 *
 * (the arguments come from -semihosting-config arg=...,arg=...; paths are relative to the
 * emulator's working directory and may not contain spaces). The posture file is written in
 * exactly armpose-sim's format, to OUTPUT.tmp first and renamed on success. dt is the
 * difference of consecutive t in double, as the host computes it; sensor_flags are 0.
 *
 * --adc is armpose-sim's ADC mode: the board application (firmware/app/app.h) with its
 * default settings on the session's raw adc_* columns, row by row through
 * replay/app_replay.c, the code the host links for the same mode; the summary is the
 * host's text without its timing. It does not combine with --bench, which measures
 * estimator_update alone, except in the board bench image (EMU_BOARD_BENCH, below).
 *
 * --bench prints `name: value unit` lines: instructions per estimator_update (mean and max
 * over every step after the one that runs the global initial fit, which is reported on its
 * own), counted with TIM2 under -icount shift=0 (emu_counter.h), and the stack: the deepest
 * use of estimator_update (the free stack is re-painted before every step) and the
 * high-water mark of the whole program. The profiling build (EMU_PROFILE, estimator.c's
 * stage hook defined by emu_profile.h) prints the per-stage breakdown instead, and the
 * sensor front end's cost when the session has the adc_* columns.
 *
 * The board bench image (EMU_BOARD_BENCH: the plain image's firmware objects, this file and
 * emu_board_bench.c) takes --adc --bench: it prints what one 1 kHz frame of the board loop
 * costs, part by part (app_step, the hand pose received over CAN, the posture and status
 * published at their rates) and their sum, and writes the posture file --adc writes. It is
 * an image of its own so that the plain one, its step counts and memory figures, stay as
 * they are without the bench's code.
 *
 * --calibrate prints the counter check (below); --fault-test reads unmapped memory, for the
 * test that a fault ends the emulation with status 3.
 *
 * --format-check reads one double per line as a C99 hex float (%a, Python's float.hex(),
 * exact) through the session reader's parser and writes "<%.9f>,<%.6f>" per line with the
 * posture formatter ("range" beyond the target's range), for the formatter's test.
 *
 * Exit status: 0 success; 1 data or I/O error (FILE:LINE: message on stderr); 2 usage;
 * 3 fault (emu_platform.c); 4 the instruction counter does not count instructions (QEMU
 * without -icount shift=0), only with --bench or --calibrate. */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <float.h>
#include <math.h>
#include <string.h>

#include "app_replay.h"
#include "emu_counter.h"
#include "emu_figure.h"
#include "emu_format.h"
#include "emu_stat.h"
#include "estimator.h"
#include "number_text.h"
#include "semihosting.h"
#include "stack_paint.h"

#ifdef EMU_BOARD_BENCH
#include "emu_board_bench.h"
#endif

#ifdef EMU_PROFILE
#include "emu_frontend_bench.h"
#include "emu_profile.h"
emu_profile_t emu_profile;
#endif

#define PROGRAM "armpose-emu"

/* The profile's front-end cost needs the adc_* sums of an SI replay; the other images read
 * the SI mode as armpose-sim does. */
#ifdef EMU_PROFILE
#define EMU_SI_MODE SESSION_MODE_SI_PLUS_ADC
#else
#define EMU_SI_MODE SESSION_MODE_SI
#endif

/* Benchmark figure names start with the core and build they measure. */
#ifndef EMU_FIGURE_PREFIX
#define EMU_FIGURE_PREFIX "m4f_"
#endif
/* What the step figure counts. */
#ifndef EMU_STEP_LABEL
#define EMU_STEP_LABEL "estimator_update, Cortex-M4F"
#endif
/* How far the counter check may miss a loop of known length: 0 for TIM2 on the
 * netduinoplus2 (one count per instruction), one count for coarser counters (the readings
 * at either end each fall somewhere within a count). */
#ifndef EMU_COUNTER_TOLERANCE
#define EMU_COUNTER_TOLERANCE 0u
#endif

enum {
    EXIT_OK = 0,
    EXIT_DATA = 1,
    EXIT_USAGE = 2,
    EXIT_COUNTER = 4
};

#define CMDLINE_MAX 768u
#define PATH_MAX_LENGTH 300u
#define OUTPUT_BUFFER 2048u

/* ---------------------------------------------------------------------------------------
 * Text output */

static void put_unsigned(bool to_stderr, uint64_t value)
{
    char text[24];
    size_t length = number_text_format_unsigned(text, value);
    text[length] = '\0';
    if (to_stderr) {
        sh_puts_stderr(text);
    } else {
        sh_puts_stdout(text);
    }
}

static void error_message(const char *a, const char *b, const char *c)
{
    sh_puts_stderr(PROGRAM ": ");
    sh_puts_stderr(a);
    sh_puts_stderr(b != NULL ? b : "");
    sh_puts_stderr(c != NULL ? c : "");
    sh_puts_stderr("\n");
}

static void host_error(const char *what, const char *path)
{
    int32_t error = sh_errno();
    sh_puts_stderr(PROGRAM ": ");
    sh_puts_stderr(path);
    sh_puts_stderr(": ");
    sh_puts_stderr(what);
    sh_puts_stderr(" (host errno ");
    put_unsigned(true, (uint64_t)(uint32_t)error);
    sh_puts_stderr(")\n");
}

/* "name: value unit" */
static void figure(const char *name, uint64_t value, const char *unit)
{
    sh_puts_stdout(name);
    sh_puts_stdout(": ");
    put_unsigned(false, value);
    sh_puts_stdout(" ");
    sh_puts_stdout(unit);
    sh_puts_stdout("\n");
}

/* ---------------------------------------------------------------------------------------
 * Command line */

typedef struct {
    char input[PATH_MAX_LENGTH];
    char output[PATH_MAX_LENGTH];
    bool bench;
    bool quiet;
    bool adc;
    bool calibrate;
    bool format_check;
    bool fault_test;
} options_t;

static bool copy_path(char *to, const char *from)
{
    size_t length = strlen(from);
    if (length == 0 || length + 8 > PATH_MAX_LENGTH) {   /* room for ".tmp" */
        return false;
    }
    memcpy(to, from, length + 1);
    return true;
}

static int parse_options(options_t *options)
{
    static char cmdline[CMDLINE_MAX];
    char *words[16];
    unsigned count = 0;
    char *p = cmdline;
    unsigned i;

    memset(options, 0, sizeof *options);
    if (!sh_get_cmdline(cmdline, sizeof cmdline)) {
        error_message("cannot read the command line (semihosting arg=...)", NULL, NULL);
        return EXIT_USAGE;
    }
    while (*p != '\0') {
        while (*p == ' ') {
            *p++ = '\0';
        }
        if (*p == '\0') {
            break;
        }
        if (count == sizeof words / sizeof words[0]) {
            error_message("too many arguments", NULL, NULL);
            return EXIT_USAGE;
        }
        words[count++] = p;
        while (*p != '\0' && *p != ' ') {
            p++;
        }
    }
    /* words[0] is the program name. */
    for (i = 1; i < count; i++) {
        const char *arg = words[i];
        if (strcmp(arg, "--bench") == 0) {
            options->bench = true;
        } else if (strcmp(arg, "--quiet") == 0) {
            options->quiet = true;
        } else if (strcmp(arg, "--adc") == 0) {
            options->adc = true;
        } else if (strcmp(arg, "--calibrate") == 0) {
            options->calibrate = true;
        } else if (strcmp(arg, "--fault-test") == 0) {
            options->fault_test = true;
        } else if (strcmp(arg, "--input") == 0 || strcmp(arg, "--output") == 0 ||
                   strcmp(arg, "--format-check") == 0) {
            bool is_output = strcmp(arg, "--output") == 0;
            if (strcmp(arg, "--format-check") == 0) {
                options->format_check = true;
                if (i + 2 >= count || !copy_path(options->input, words[i + 1]) ||
                    !copy_path(options->output, words[i + 2])) {
                    error_message("--format-check needs VALUES OUT", NULL, NULL);
                    return EXIT_USAGE;
                }
                i += 2;
                continue;
            }
            if (i + 1 >= count || !copy_path(is_output ? options->output : options->input,
                                             words[i + 1])) {
                error_message(arg, " needs a path (at most 290 characters)", NULL);
                return EXIT_USAGE;
            }
            i++;
        } else {
            error_message("unknown argument '", arg, "'");
            return EXIT_USAGE;
        }
    }
    if (!options->calibrate && !options->format_check && !options->fault_test &&
        (options->input[0] == '\0' || options->output[0] == '\0')) {
        error_message("usage: [--adc] --input SESSION.csv --output POSTURE.csv [--bench]"
                      " [--quiet] | --format-check VALUES OUT | --calibrate | --fault-test",
                      NULL, NULL);
        return EXIT_USAGE;
    }
#ifndef EMU_BOARD_BENCH
    if (options->adc && options->bench) {
        error_message("--bench measures estimator_update alone: not with --adc", NULL, NULL);
        return EXIT_USAGE;
    }
#endif
    return EXIT_OK;
}

/* ---------------------------------------------------------------------------------------
 * Counter check: a loop of known length, timed by TIM2 and by SysTick */

/* Instructions between the two counter reads: 2 per iteration plus a constant. */
__attribute__((noinline)) static void counted_loop(uint32_t iterations, uint32_t *tim2,
                                                   uint32_t *systick)
{
    uint32_t t0 = emu_counter_read();
    uint32_t s0 = emu_systick_read();
    __asm__ volatile("1: subs %0, %0, #1\n"
                     "   bne 1b\n"
                     : "+r"(iterations)
                     :
                     : "cc");
    uint32_t s1 = emu_systick_read();
    uint32_t t1 = emu_counter_read();
    *tim2 = t1 - t0;
    *systick = (s0 - s1) & STM32F4_SYSTICK_MAX;
}

/* true if TIM2 counts exactly one per instruction; reports the SysTick rate on request. */
static bool check_counter(bool verbose)
{
    const uint32_t short_loop = 1000u;
    const uint32_t long_loop = 101000u;          /* 200,000 more instructions */
    uint32_t tim2_short, tim2_long, tick_short, tick_long;
    counted_loop(short_loop, &tim2_short, &tick_short);
    counted_loop(long_loop, &tim2_long, &tick_long);
    uint32_t tim2 = tim2_long - tim2_short;
    uint32_t ticks = tick_long - tick_short;
    uint32_t expected = 2u * (long_loop - short_loop);
    if (verbose) {
        figure("calibration_instructions", expected, "instructions (a loop of known length)");
        figure("calibration_tim2_counts", tim2, "counts");
        figure("calibration_systick_ticks", ticks, "ticks");
        figure("calibration_systick_ticks_per_1000_instructions",
               ((uint64_t)ticks * 1000u + expected / 2u) / expected, "ticks");
    }
    if (tim2 + EMU_COUNTER_TOLERANCE < expected || tim2 > expected + EMU_COUNTER_TOLERANCE) {
        error_message("the counter does not count instructions: run QEMU with -icount shift=0",
                      NULL, NULL);
        return false;
    }
    return true;
}

/* ---------------------------------------------------------------------------------------
 * Output file */

typedef struct {
    int32_t handle;
    char buffer[OUTPUT_BUFFER];
    uint32_t used;
    bool failed;
} output_t;

static bool output_drain(output_t *out)
{
    if (!out->failed && out->used > 0) {
        out->failed = !sh_write(out->handle, out->buffer, out->used);
        out->used = 0;
    }
    return !out->failed;
}

static bool output_room(output_t *out, uint32_t bytes)
{
    return sizeof out->buffer - out->used >= bytes || output_drain(out);
}

static bool output_text(output_t *out, const char *text, uint32_t length)
{
    if (!output_room(out, length)) {
        return false;
    }
    memcpy(out->buffer + out->used, text, length);
    out->used += length;
    return true;
}

/* ---------------------------------------------------------------------------------------
 * Replay */

static float to_float(double value)
{
    /* As the host reader: beyond the float range is inf, which the estimator rejects. */
    if (value > (double)FLT_MAX) {
        return (float)HUGE_VAL;
    }
    if (value < -(double)FLT_MAX) {
        return -(float)HUGE_VAL;
    }
    return (float)value;
}

static void row_to_sample(const session_values_t *row, estimator_sample_t *s)
{
    const double *v = row->value;
    memset(s, 0, sizeof *s);
    s->gyro_radps = (vec3_t){to_float(v[SESSION_COL_GYRO_X]), to_float(v[SESSION_COL_GYRO_Y]),
                             to_float(v[SESSION_COL_GYRO_Z])};
    s->accel_a_mps2 = (vec3_t){to_float(v[SESSION_COL_ACC_A_X]), to_float(v[SESSION_COL_ACC_A_Y]),
                               to_float(v[SESSION_COL_ACC_A_Z])};
    s->accel_b_mps2 = (vec3_t){to_float(v[SESSION_COL_ACC_B_X]), to_float(v[SESSION_COL_ACC_B_Y]),
                               to_float(v[SESSION_COL_ACC_B_Z])};
    s->wrist_m = (vec3_t){to_float(v[SESSION_COL_WRIST_X]), to_float(v[SESSION_COL_WRIST_Y]),
                          to_float(v[SESSION_COL_WRIST_Z])};
    s->hand = (quat_t){to_float(v[SESSION_COL_HAND_Q0]), to_float(v[SESSION_COL_HAND_Q1]),
                       to_float(v[SESSION_COL_HAND_Q2]), to_float(v[SESSION_COL_HAND_Q3])};
}

typedef struct {
    uint32_t samples;
    uint32_t rejected;
    uint32_t gyro_only;
    uint32_t restarts;
    emu_stat_t step;
    uint32_t fit_steps;
    uint32_t fit_max;             /* steps that ran the global initial fit */
    uint32_t step_stack_max;
    uint32_t program_stack_max;
#ifdef EMU_PROFILE
    emu_stat_t stage[ESTIMATOR_STAGE_COUNT];
    emu_stat_t other;
    emu_stat_t profiled_step;
    emu_stat_t frontend;
    uint32_t residual;            /* hook instructions charged per call */
    bool frontend_ok;
#endif
} replay_stats_t;

#ifdef EMU_PROFILE
/* Instructions the hook leaves in the charged stretch per call: two hooks in a row. */
__attribute__((noinline)) static uint32_t profile_residual(void)
{
    memset(&emu_profile, 0, sizeof emu_profile);
    emu_profile.mark = emu_profile.last_entry = emu_counter_read();
    emu_profile_stage(ESTIMATOR_STAGE_INPUT);
    emu_profile_stage(ESTIMATOR_STAGE_POSTURE);
    return emu_profile.charged[ESTIMATOR_STAGE_POSTURE];
}

static void profile_step(replay_stats_t *stats, uint32_t whole)
{
    uint32_t calls = 0;
    uint32_t staged = 0;
    unsigned i;
    emu_profile.excluded += emu_profile.mark - emu_profile.last_entry;
    for (i = 0; i < ESTIMATOR_STAGE_COUNT; i++) {
        uint32_t overhead = stats->residual * emu_profile.calls[i];
        uint32_t charged = emu_profile.charged[i];
        uint32_t net = charged > overhead ? charged - overhead : 0u;
        emu_stat_add(&stats->stage[i], net);
        staged += net;
        calls += emu_profile.calls[i];
    }
    uint32_t hooks = emu_profile.excluded + stats->residual * calls;
    uint32_t net_whole = whole > hooks ? whole - hooks : 0u;
    emu_stat_add(&stats->profiled_step, net_whole);
    emu_stat_add(&stats->other, net_whole > staged ? net_whole - staged : 0u);
}
#endif

/* The robot pose of a row, as the application receives it. */
static vec3_t row_wrist(const double *v)
{
    return (vec3_t){to_float(v[SESSION_COL_WRIST_X]), to_float(v[SESSION_COL_WRIST_Y]),
                    to_float(v[SESSION_COL_WRIST_Z])};
}

static quat_t row_hand(const double *v)
{
    return (quat_t){to_float(v[SESSION_COL_HAND_Q0]), to_float(v[SESSION_COL_HAND_Q1]),
                    to_float(v[SESSION_COL_HAND_Q2]), to_float(v[SESSION_COL_HAND_Q3])};
}

typedef enum {
    ROW_WRITTEN,
    ROW_OUTPUT_FAILED,            /* the output reported its own error: stop, then drain */
    ROW_RANGE_ERROR               /* reported here */
} row_write_t;

static row_write_t write_row(const session_stream_t *session, output_t *out, double t,
                             const estimator_output_t *posture, uint32_t *nonfinite)
{
    char line[EMU_ROW_MAX];
    size_t length = emu_format_row(line, t, posture, nonfinite);
    if (length == 0) {
        error_message(session->name, ": an output value is beyond the target's range",
                      " (|value| * 10^decimals >= 9e18)");
        return ROW_RANGE_ERROR;
    }
    return output_text(out, line, (uint32_t)length) ? ROW_WRITTEN : ROW_OUTPUT_FAILED;
}

/* After the last row (or a failed one): the reader's error, the output's, the warning. */
static int finish_replay(const session_stream_t *session, session_status_t status,
                         output_t *out, uint32_t nonfinite)
{
    if (status == SESSION_ERROR) {
        error_message(session_stream_error(session)->message, NULL, NULL);
        return EXIT_DATA;
    }
    if (!output_drain(out)) {
        return EXIT_DATA;
    }
    if (nonfinite > 0) {
        sh_puts_stderr(PROGRAM ": warning: ");
        put_unsigned(true, nonfinite);
        sh_puts_stderr(" non-finite output values written as nan\n");
    }
    return EXIT_OK;
}

static int replay(session_stream_t *session, estimator_t *estimator, output_t *out,
                  replay_stats_t *stats)
{
    session_values_t row;
    estimator_output_t posture;
    double previous_t = 0.0;
    uint32_t nonfinite = 0;
    session_status_t status;

#ifdef EMU_PROFILE
    stats->residual = profile_residual();
    stats->frontend_ok = emu_frontend_init();
#endif
    while ((status = session_stream_next(session, &row)) == SESSION_OK) {
        estimator_sample_t sample;
        row_to_sample(&row, &sample);
        if (stats->samples > 0) {
            double dt = row.value[SESSION_COL_T] - previous_t;
            sample.dt_s = dt < 1e30 ? (float)dt : 1e30f;
        }
        previous_t = row.value[SESSION_COL_T];

        /* Everything used since the last paint (reader, formatter, the last step). */
        uint32_t program = stack_high_water_bytes();
        if (program > stats->program_stack_max) {
            stats->program_stack_max = program;
        }
        uintptr_t top = stack_paint();
        bool was_started = estimator_started(estimator);

#ifdef ARMPOSE_ARITH_FIXED
        /* The fixed-point core alone: a board without an FPU feeds it in Q formats from its
         * front end, so the float conversions of this replay are not part of its step. */
        fx_estimator_sample_t fixed_sample;
        fx_estimator_output_t fixed_posture;
        fx_estimator_sample_from_float(&sample, &fixed_sample);
#endif
        uint32_t start = emu_counter_read();
#ifdef EMU_PROFILE
        memset(&emu_profile, 0, sizeof emu_profile);
        emu_profile.mark = emu_profile.last_entry = start;
#endif
#ifdef ARMPOSE_ARITH_FIXED
        uint32_t flags = fx_estimator_update(&estimator->fixed, &fixed_sample, &fixed_posture);
        uint32_t whole = emu_counter_read() - start;
        fx_estimator_output_to_float(&fixed_posture, &posture);
#else
        uint32_t flags = estimator_update(estimator, &sample, &posture);
        uint32_t whole = emu_counter_read() - start;
#endif

        uint32_t depth = stack_used_below(top);
        if (depth > stats->step_stack_max) {
            stats->step_stack_max = depth;
        }
        /* A global fit happened when the estimator started here, or restarted after a gap
         * and fitted again within the same call. */
        bool fitted = estimator_started(estimator) &&
                      (!was_started || (flags & ESTIMATOR_FLAG_RESTARTED) != 0u);
        if (fitted) {
            stats->fit_steps++;
            if (whole > stats->fit_max) {
                stats->fit_max = whole;
            }
        } else {
            emu_stat_add(&stats->step, whole);
#ifdef EMU_PROFILE
            profile_step(stats, whole);
#endif
        }
#ifdef EMU_PROFILE
        if (stats->frontend_ok && session_stream_has(session, SESSION_SLOT_ADC_FIRST)) {
            uint32_t cost;
            if (!emu_frontend_step(&row.value[SESSION_SLOT_ADC_FIRST], &cost)) {
                error_message(session->name, ": an adc_* value is not a count", NULL);
                return EXIT_DATA;
            }
            emu_stat_add(&stats->frontend, cost);
        }
#endif
        stats->samples++;
        stats->rejected += (flags & ESTIMATOR_FLAG_INPUT_REJECTED) != 0;
        stats->gyro_only += (flags & ESTIMATOR_FLAG_GYRO_ONLY) != 0;
        stats->restarts += (flags & ESTIMATOR_FLAG_RESTARTED) != 0;

        row_write_t written = write_row(session, out, row.value[SESSION_COL_T], &posture,
                                        &nonfinite);
        if (written == ROW_RANGE_ERROR) {
            return EXIT_DATA;
        }
        if (written == ROW_OUTPUT_FAILED) {
            break;
        }
    }
    return finish_replay(session, status, out, nonfinite);
}

/* ADC mode: every row through the board application. */
static int replay_adc(session_stream_t *session, app_replay_t *app, output_t *out)
{
    session_values_t row;
    app_step_result_t result;
    uint32_t nonfinite = 0;
    session_status_t status;

    while ((status = session_stream_next(session, &row)) == SESSION_OK) {
        const double *v = row.value;
        vec3_t wrist = row_wrist(v);
        quat_t hand = row_hand(v);
        app_replay_row(app, row.time_us, row.adc, wrist, hand, &result);
        row_write_t written = write_row(session, out, v[SESSION_COL_T], &result.output, &nonfinite);
        if (written == ROW_RANGE_ERROR) {
            return EXIT_DATA;
        }
        if (written == ROW_OUTPUT_FAILED) {
            break;
        }
    }
    return finish_replay(session, status, out, nonfinite);
}

static void print_bench(const replay_stats_t *s)
{
#ifdef EMU_PROFILE
    static const char *const names[ESTIMATOR_STAGE_COUNT] = {
        [ESTIMATOR_STAGE_INPUT] = "input",
        [ESTIMATOR_STAGE_PREDICT] = "ekf_predict",
        [ESTIMATOR_STAGE_UPDATE] = "ekf_update",
        [ESTIMATOR_STAGE_GAUSS_NEWTON] = "gauss_newton",
        [ESTIMATOR_STAGE_POSTURE] = "posture",
    };
    unsigned i;
    char name[64];
    for (i = 0; i < ESTIMATOR_STAGE_COUNT; i++) {
        size_t n = strlen(names[i]);
        const size_t prefix = sizeof EMU_FIGURE_PREFIX - 1;
        memcpy(name, EMU_FIGURE_PREFIX, prefix);
        memcpy(name + prefix, names[i], n);
        memcpy(name + prefix + n, "_instructions_mean", sizeof "_instructions_mean");
        figure(name, emu_stat_mean(&s->stage[i]), "instructions");
        memcpy(name + prefix + n, "_instructions_max", sizeof "_instructions_max");
        figure(name, s->stage[i].max, "instructions");
    }
    figure(EMU_FIGURE_PREFIX "other_instructions_mean", emu_stat_mean(&s->other),
           "instructions (call, flags, publish: the rest of the step)");
    figure(EMU_FIGURE_PREFIX "profiled_step_instructions_mean", emu_stat_mean(&s->profiled_step),
           "instructions (sum of the stages; hook bookkeeping taken out)");
    figure(EMU_FIGURE_PREFIX "profile_hook_residual", s->residual, "instructions per hook call (subtracted)");
    if (s->frontend.count > 0) {
        figure(EMU_FIGURE_PREFIX "frontend_instructions_mean", emu_stat_mean(&s->frontend),
               "instructions (sensor_frontend_convert, adc_* columns)");
        figure(EMU_FIGURE_PREFIX "frontend_instructions_max", s->frontend.max, "instructions");
    } else {
        sh_puts_stdout(EMU_FIGURE_PREFIX "frontend_instructions_mean: n/a (no adc_* columns or the front "
                       "end did not initialise)\n");
    }
#else
    figure(EMU_FIGURE_PREFIX "step_instructions_mean", emu_stat_mean(&s->step),
           "instructions (" EMU_STEP_LABEL ", -O2, QEMU -icount shift=0)");
    figure(EMU_FIGURE_PREFIX "step_instructions_max", s->step.max, "instructions");
    figure(EMU_FIGURE_PREFIX "steps_measured", s->step.count, "steps");
    figure(EMU_FIGURE_PREFIX "initial_fit_instructions", s->fit_max,
           "instructions (the first sample's global fit, not in the max)");
    figure(EMU_FIGURE_PREFIX "step_stack_bytes", s->step_stack_max,
           "bytes (estimator_update, deepest painted use)");
    figure(EMU_FIGURE_PREFIX "stack_high_water_bytes", s->program_stack_max,
           "bytes (whole emulated program, painted)");
    figure(EMU_FIGURE_PREFIX "stack_size_bytes", stack_size_bytes(), "bytes");
#endif
}

#ifdef EMU_BOARD_BENCH
/* ADC mode with the board's CAN work around each step, every part counted. */
static int replay_board(session_stream_t *session, app_replay_t *app, output_t *out,
                        emu_board_bench_t *bench)
{
    session_values_t row;
    app_step_result_t result;
    uint32_t nonfinite = 0;
    session_status_t status;

    emu_board_bench_init(bench);
    while ((status = session_stream_next(session, &row)) == SESSION_OK) {
        const double *v = row.value;
        vec3_t wrist = row_wrist(v);
        quat_t hand = row_hand(v);
        emu_board_row_t taken = emu_board_bench_row(bench, app, row.time_us, row.adc, wrist,
                                                    hand, &result);
        if (taken != EMU_BOARD_ROW_OK) {
            /* Counting on would time the reject paths, not the board's normal frame. */
            error_message(session->name,
                          taken == EMU_BOARD_ROW_POSE_UNSENDABLE
                              ? ": a hand pose the CAN frames cannot carry (--bench)"
                              : ": the CAN receiver did not take a hand pose whole (--bench)",
                          NULL);
            return EXIT_DATA;
        }
        row_write_t written = write_row(session, out, v[SESSION_COL_T], &result.output, &nonfinite);
        if (written == ROW_RANGE_ERROR) {
            return EXIT_DATA;
        }
        if (written == ROW_OUTPUT_FAILED) {
            break;
        }
    }
    return finish_replay(session, status, out, nonfinite);
}

/* value / 100 with two decimals: "12.34". */
static void put_hundredths(uint64_t value)
{
    char decimals[4] = {'.', (char)('0' + value / 10u % 10u), (char)('0' + value % 10u), '\0'};
    put_unsigned(false, value / 100u);
    sh_puts_stdout(decimals);
}

/* The core's cycles per frame: 168 MHz at 1 kHz. */
#define CORE_CYCLES_PER_FRAME 168000u

static void print_board_bench(const emu_board_bench_t *b)
{
    uint64_t frame = emu_board_bench_frame_mean(b);
    figure(EMU_FIGURE_PREFIX "app_step_instructions_mean", emu_stat_mean(&b->app_step),
           "instructions (app_step: front end, pose supervision, estimator; --adc)");
    figure(EMU_FIGURE_PREFIX "app_step_instructions_max", b->app_step.max, "instructions");
    figure(EMU_FIGURE_PREFIX "app_steps_measured", b->app_step.count,
           "frames (every frame but the global fit's)");
    figure(EMU_FIGURE_PREFIX "can_receive_pose_instructions_mean", emu_stat_mean(&b->receive),
           "instructions (can_receiver_process: HandPoseWrist + HandPoseOrientation of a"
           " sample, decoded and paired)");
    figure(EMU_FIGURE_PREFIX "can_receive_pose_instructions_max", b->receive.max, "instructions");
    figure(EMU_FIGURE_PREFIX "can_receive_frame_check_instructions_mean", emu_stat_mean(&b->frame_check),
           "instructions (of which can_frame_check, both frames: id, DLC, CRC-8, counter)");
    figure(EMU_FIGURE_PREFIX "can_receive_decode_instructions_mean", emu_stat_mean(&b->decode),
           "instructions (of which hand_pose_decode_wrist + hand_pose_decode_orientation)");
    figure(EMU_FIGURE_PREFIX "can_crc8_frame_instructions_mean", emu_stat_mean(&b->crc),
           "instructions (can_crc8_frame, one frame: in every check and every seal)");
    figure(EMU_FIGURE_PREFIX "can_publish_posture_instructions_mean", emu_stat_mean(&b->posture),
           "instructions (can_publish_posture: 5 frames, per call)");
    figure(EMU_FIGURE_PREFIX "can_publish_status_instructions_mean", emu_stat_mean(&b->status),
           "instructions (can_publish_status: 3 frames, per call)");
    figure(EMU_FIGURE_PREFIX "can_publish_instructions_per_frame_mean", emu_stat_mean(&b->publish),
           "instructions (both, amortised at the default rates, posture every 10th frame,"
           " status every 100th; queue and CAN driver not counted)");
    figure(EMU_FIGURE_PREFIX "board_frame_instructions_mean", frame,
           "instructions (app step + pose receive + publish, the sum of the three means)");
    figure(EMU_FIGURE_PREFIX "board_frame_instructions_max", b->frame.max,
           "instructions (the worst single frame)");
    sh_puts_stdout(EMU_FIGURE_PREFIX "board_frame_core_percent: ");
    put_hundredths((frame * 10000u + CORE_CYCLES_PER_FRAME / 2u) / CORE_CYCLES_PER_FRAME);
    sh_puts_stdout(" % (of a 168 MHz core at 1 kHz, 168,000 cycles a frame, at one"
                   " instruction per cycle)\n");
    figure(EMU_FIGURE_PREFIX "counter_overhead", b->overhead,
           "instructions per count (two back-to-back reads; subtracted)");
}
#endif

/* ---------------------------------------------------------------------------------------
 * Formatter check */

/* One formatted line "<%.9f>,<%.6f>\n" for value ("range" where it is refused). */
static bool format_check_line(output_t *out, double value)
{
    char text[2 * EMU_FIELD_MAX + 2];
    size_t n = emu_format_value(text, value, 9u);
    size_t m;
    if (n == 0) {
        memcpy(text, "range", 5);
        n = 5;
    }
    text[n++] = ',';
    m = emu_format_value(text + n, value, 6u);
    if (m == 0) {
        memcpy(text + n, "range", 5);
        m = 5;
    }
    n += m;
    text[n++] = '\n';
    return output_text(out, text, (uint32_t)n);
}

static int format_check(const options_t *options, output_t *out)
{
    int32_t in = sh_open(options->input, SH_MODE_READ_BINARY);
    char chunk[256];
    char number[64];
    size_t length = 0;
    bool too_long = false;
    uint32_t line = 1;
    int32_t got;

    if (in < 0) {
        host_error("cannot open", options->input);
        return EXIT_DATA;
    }
    while ((got = sh_read(in, chunk, sizeof chunk)) > 0) {
        int32_t i;
        for (i = 0; i < got; i++) {
            double value;
            if (chunk[i] != '\n') {
                too_long = too_long || length == sizeof number;
                if (!too_long) {
                    number[length++] = chunk[i];
                }
                continue;
            }
            if (too_long || !number_text_parse_double(number, length, &value)) {
                break;
            }
            if (!format_check_line(out, value)) {
                (void)sh_close(in);
                return EXIT_DATA;
            }
            length = 0;
            line++;
        }
        if (i < got) {
            got = -2;
            break;
        }
    }
    (void)sh_close(in);
    if (got < 0 || length != 0) {
        sh_puts_stderr(PROGRAM ": ");
        sh_puts_stderr(options->input);
        sh_puts_stderr(":");
        put_unsigned(true, line);
        sh_puts_stderr(": expected a number\n");
        return EXIT_DATA;
    }
    return output_drain(out) ? EXIT_OK : EXIT_DATA;
}

/* ---------------------------------------------------------------------------------------
 * Main */

static session_stream_t session;
static estimator_t estimator;
static output_t output;
static replay_stats_t stats;
static app_replay_t app;
#ifdef EMU_BOARD_BENCH
static emu_board_bench_t board_bench;
#endif

int main(void)
{
    options_t options;
    char temp_path[PATH_MAX_LENGTH];
    int32_t input;
    estimator_config_t config;
    estimator_error_t init_error;
    int status = parse_options(&options);

    if (status != EXIT_OK) {
        return status;
    }
    if (options.fault_test) {
        /* A read from the unpopulated FSMC bank: a bus fault, which must end the run with
         * the fault report and status 3 rather than hang. */
        return (int)*(volatile uint32_t *)0x60000000u;
    }
    emu_counter_start();
    if (options.calibrate) {
        return check_counter(true) ? EXIT_OK : EXIT_COUNTER;
    }
    if (options.bench && !check_counter(false)) {
        return EXIT_COUNTER;
    }

    if (options.adc) {
        app_settings_t settings;
        app_settings_default(&settings);
        if (app_replay_init(&app, &settings) != APP_OK) {
            error_message("invalid configuration: the application refused its defaults",
                          NULL, NULL);
            return EXIT_USAGE;
        }
    } else {
        estimator_config_default(&config);
        init_error = estimator_init(&estimator, &config);
        if (init_error != ESTIMATOR_OK) {
            error_message("invalid configuration: ", estimator_error_string(init_error),
                          NULL);
            return EXIT_USAGE;
        }
    }

    input = -1;
    if (!options.format_check) {
        input = sh_open(options.input, SH_MODE_READ_BINARY);
        if (input < 0) {
            host_error("cannot open", options.input);
            return EXIT_DATA;
        }
        /* The header first: a wrong file fails before the output is created. */
        if (emu_open_session(&session, &input, options.input,
                             options.adc ? SESSION_MODE_ADC : EMU_SI_MODE) != SESSION_OK) {
            error_message(session_stream_error(&session)->message, NULL, NULL);
            (void)sh_close(input);
            return EXIT_DATA;
        }
    }

    size_t length = strlen(options.output);
    memcpy(temp_path, options.output, length);
    memcpy(temp_path + length, ".tmp", sizeof ".tmp");
    output.handle = sh_open(temp_path, SH_MODE_WRITE_BINARY);
    if (output.handle < 0) {
        host_error("cannot create", temp_path);
        if (input >= 0) {
            (void)sh_close(input);
        }
        return EXIT_DATA;
    }

    if (options.format_check) {
        status = format_check(&options, &output);
    } else {
        if (!output_text(&output, EMU_POSTURE_HEADER, sizeof EMU_POSTURE_HEADER - 1)) {
            status = EXIT_DATA;
#ifdef EMU_BOARD_BENCH
        } else if (options.adc && options.bench) {
            status = replay_board(&session, &app, &output, &board_bench);
#endif
        } else if (options.adc) {
            status = replay_adc(&session, &app, &output);
        } else {
            status = replay(&session, &estimator, &output, &stats);
        }
        (void)sh_close(input);
    }
    if (output.failed) {
        host_error("write error", temp_path);
        status = EXIT_DATA;
    }
    if (!sh_close(output.handle) && status == EXIT_OK) {
        host_error("write error", temp_path);
        status = EXIT_DATA;
    }
    if (status == EXIT_OK && !sh_rename(temp_path, options.output)) {
        host_error("cannot rename the temporary output to it", options.output);
        status = EXIT_DATA;
    }
    if (status != EXIT_OK) {
        (void)sh_remove(temp_path);
        return status;
    }

    if (options.adc && !options.quiet) {
        char line[APP_REPLAY_SUMMARY_MAX];
        (void)app_replay_summary_counts(&app, line);
        sh_puts_stderr(PROGRAM ": ");
        sh_puts_stderr(line);
        sh_puts_stderr("\n" PROGRAM ": ");
        (void)app_replay_summary_app(&app, line);
        sh_puts_stderr(line);
        sh_puts_stderr("\n");
    } else if (!options.format_check && !options.quiet) {
        sh_puts_stderr(PROGRAM ": ");
        put_unsigned(true, stats.samples);
        sh_puts_stderr(" samples, ");
        put_unsigned(true, stats.rejected);
        sh_puts_stderr(" rejected, ");
        put_unsigned(true, stats.gyro_only);
        sh_puts_stderr(" gyro-only, ");
        put_unsigned(true, stats.restarts);
        sh_puts_stderr(" restarts\n");
    }
#ifdef EMU_BOARD_BENCH
    if (options.bench && options.adc) {
        print_board_bench(&board_bench);
        return EXIT_OK;
    }
#endif
    if (options.bench) {
        print_bench(&stats);
    }
    return EXIT_OK;
}
