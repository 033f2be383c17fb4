/* The replay program's command line, posture file and modes common to every image
 * (emu_replay.h). */
#include "emu_replay.h"

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "emu_counter.h"
#include "emu_figure.h"
#include "emu_format.h"
#include "number_text.h"
#include "semihosting.h"

#define PROGRAM "armpose-emu"

/* How far the counter check may miss a loop of known length: 0 for TIM2 on the
 * netduinoplus2 (one count per instruction), one count for coarser counters (the readings
 * at either end each fall somewhere within a count). */
#ifndef EMU_COUNTER_TOLERANCE
#define EMU_COUNTER_TOLERANCE 0u
#endif

#define CMDLINE_MAX 768u
#define PATH_MAX_LENGTH 300u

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

void emu_replay_error(const char *a, const char *b, const char *c)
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
    if (length == 0 || length + 8 > PATH_MAX_LENGTH) { /* room for ".tmp" */
        return false;
    }
    memcpy(to, from, length + 1);
    return true;
}

static int parse_options(options_t *options, bool adc_bench)
{
    static char cmdline[CMDLINE_MAX];
    char *words[16];
    unsigned count = 0;
    char *p = cmdline;
    unsigned i;

    memset(options, 0, sizeof *options);
    if (!sh_get_cmdline(cmdline, sizeof cmdline)) {
        emu_replay_error("cannot read the command line (semihosting arg=...)", NULL, NULL);
        return EMU_EXIT_USAGE;
    }
    while (*p != '\0') {
        while (*p == ' ') {
            *p++ = '\0';
        }
        if (*p == '\0') {
            break;
        }
        if (count == sizeof words / sizeof words[0]) {
            emu_replay_error("too many arguments", NULL, NULL);
            return EMU_EXIT_USAGE;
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
                    emu_replay_error("--format-check needs VALUES OUT", NULL, NULL);
                    return EMU_EXIT_USAGE;
                }
                i += 2;
                continue;
            }
            if (i + 1 >= count ||
                !copy_path(is_output ? options->output : options->input, words[i + 1])) {
                emu_replay_error(arg, " needs a path (at most 290 characters)", NULL);
                return EMU_EXIT_USAGE;
            }
            i++;
        } else {
            emu_replay_error("unknown argument '", arg, "'");
            return EMU_EXIT_USAGE;
        }
    }
    if (!options->calibrate && !options->format_check && !options->fault_test &&
        (options->input[0] == '\0' || options->output[0] == '\0')) {
        emu_replay_error("usage: [--adc] --input SESSION.csv --output POSTURE.csv [--bench]"
                         " [--quiet] | --format-check VALUES OUT | --calibrate | --fault-test",
                         NULL, NULL);
        return EMU_EXIT_USAGE;
    }
    if (options->adc && options->bench && !adc_bench) {
        emu_replay_error("--bench measures estimator_update alone: not with --adc", NULL, NULL);
        return EMU_EXIT_USAGE;
    }
    return EMU_EXIT_OK;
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
    const uint32_t long_loop = 101000u; /* 200,000 more instructions */
    uint32_t tim2_short, tim2_long, tick_short, tick_long;
    counted_loop(short_loop, &tim2_short, &tick_short);
    counted_loop(long_loop, &tim2_long, &tick_long);
    uint32_t tim2 = tim2_long - tim2_short;
    uint32_t ticks = tick_long - tick_short;
    uint32_t expected = 2u * (long_loop - short_loop);
    if (verbose) {
        emu_figure("calibration_instructions", expected, "instructions (a loop of known length)");
        emu_figure("calibration_tim2_counts", tim2, "counts");
        emu_figure("calibration_systick_ticks", ticks, "ticks");
        emu_figure("calibration_systick_ticks_per_1000_instructions",
                   (int64_t)(((uint64_t)ticks * 1000u + expected / 2u) / expected), "ticks");
    }
    if (tim2 + EMU_COUNTER_TOLERANCE < expected || tim2 > expected + EMU_COUNTER_TOLERANCE) {
        emu_replay_error("the counter does not count instructions: run QEMU with -icount shift=0",
                         NULL, NULL);
        return false;
    }
    return true;
}

/* ---------------------------------------------------------------------------------------
 * Output file */

static bool output_drain(emu_output_t *out)
{
    if (!out->failed && out->used > 0) {
        out->failed = !sh_write(out->handle, out->buffer, out->used);
        out->used = 0;
    }
    return !out->failed;
}

static bool output_room(emu_output_t *out, uint32_t bytes)
{
    return sizeof out->buffer - out->used >= bytes || output_drain(out);
}

static bool output_text(emu_output_t *out, const char *text, uint32_t length)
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

emu_row_write_t emu_replay_write_row(const session_stream_t *session, emu_output_t *out, double t,
                                     const estimator_output_t *posture, uint32_t *nonfinite)
{
    char line[EMU_ROW_MAX];
    size_t length = emu_format_row(line, t, posture, nonfinite);
    if (length == 0) {
        emu_replay_error(session->name, ": an output value is beyond the target's range",
                         " (|value| * 10^decimals >= 9e18)");
        return EMU_ROW_RANGE_ERROR;
    }
    return output_text(out, line, (uint32_t)length) ? EMU_ROW_WRITTEN : EMU_ROW_OUTPUT_FAILED;
}

int emu_replay_finish(const session_stream_t *session, session_status_t status, emu_output_t *out,
                      uint32_t nonfinite)
{
    if (status == SESSION_ERROR) {
        emu_replay_error(session_stream_error(session)->message, NULL, NULL);
        return EMU_EXIT_DATA;
    }
    if (!output_drain(out)) {
        return EMU_EXIT_DATA;
    }
    if (nonfinite > 0) {
        sh_puts_stderr(PROGRAM ": warning: ");
        put_unsigned(true, nonfinite);
        sh_puts_stderr(" non-finite output values written as nan\n");
    }
    return EMU_EXIT_OK;
}

/* The plain ADC mode's row: the application as the host replays it. */
static bool app_row(const session_stream_t *session, app_replay_t *app, const session_values_t *row,
                    app_step_result_t *result)
{
    (void)session;
    app_replay_row(app, row->time_us, row->adc, session_wrist(row), session_hand(row), result);
    return true;
}

/* ADC mode: every row through the board application, by the image's row function. */
static int replay_adc(session_stream_t *session, app_replay_t *app, emu_output_t *out,
                      emu_adc_row_t step_row)
{
    session_values_t row;
    app_step_result_t result;
    uint32_t nonfinite = 0;
    session_status_t status;

    while ((status = session_stream_next(session, &row)) == SESSION_OK) {
        if (!step_row(session, app, &row, &result)) {
            return EMU_EXIT_DATA;
        }
        emu_row_write_t written = emu_replay_write_row(session, out, row.value[SESSION_COL_T],
                                                       &result.output, &nonfinite);
        if (written == EMU_ROW_RANGE_ERROR) {
            return EMU_EXIT_DATA;
        }
        if (written == EMU_ROW_OUTPUT_FAILED) {
            break;
        }
    }
    return emu_replay_finish(session, status, out, nonfinite);
}

/* ---------------------------------------------------------------------------------------
 * Formatter check */

/* One formatted line "<%.9f>,<%.6f>\n" for value ("range" where it is refused). */
static bool format_check_line(emu_output_t *out, double value)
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

static int format_check(const options_t *options, emu_output_t *out)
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
        return EMU_EXIT_DATA;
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
                return EMU_EXIT_DATA;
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
        return EMU_EXIT_DATA;
    }
    return output_drain(out) ? EMU_EXIT_OK : EMU_EXIT_DATA;
}

/* ---------------------------------------------------------------------------------------
 * Main */

static session_stream_t session;
static estimator_t estimator;
static emu_output_t output;
static emu_replay_counts_t counts;
static app_replay_t app;

int emu_replay_main(const emu_replay_image_t *image)
{
    options_t options;
    char temp_path[PATH_MAX_LENGTH];
    int32_t input;
    estimator_config_t config;
    estimator_error_t init_error;
    int status = parse_options(&options, image->adc_bench_row != NULL);

    if (status != EMU_EXIT_OK) {
        return status;
    }
    if (options.fault_test) {
        /* A read from the unpopulated FSMC bank: a bus fault, which must end the run with
         * the fault report and status 3 rather than hang. */
        return (int)*(volatile uint32_t *)0x60000000u;
    }
    emu_counter_start();
    if (options.calibrate) {
        return check_counter(true) ? EMU_EXIT_OK : EMU_EXIT_COUNTER;
    }
    if (options.bench && !check_counter(false)) {
        return EMU_EXIT_COUNTER;
    }

    if (options.adc) {
        app_settings_t settings;
        app_settings_default(&settings);
        if (app_replay_init(&app, &settings) != APP_OK) {
            emu_replay_error("invalid configuration: the application refused its defaults", NULL,
                             NULL);
            return EMU_EXIT_USAGE;
        }
    } else {
        estimator_config_default(&config);
        init_error = estimator_init(&estimator, &config);
        if (init_error != ESTIMATOR_OK) {
            emu_replay_error("invalid configuration: ", estimator_error_string(init_error), NULL);
            return EMU_EXIT_USAGE;
        }
    }

    input = -1;
    if (!options.format_check) {
        input = sh_open(options.input, SH_MODE_READ_BINARY);
        if (input < 0) {
            host_error("cannot open", options.input);
            return EMU_EXIT_DATA;
        }
        /* The header first: a wrong file fails before the output is created. */
        if (emu_open_session(&session, &input, options.input,
                             options.adc ? SESSION_MODE_ADC : image->si_mode) != SESSION_OK) {
            emu_replay_error(session_stream_error(&session)->message, NULL, NULL);
            (void)sh_close(input);
            return EMU_EXIT_DATA;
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
        return EMU_EXIT_DATA;
    }

    if (options.format_check) {
        status = format_check(&options, &output);
    } else {
        if (!output_text(&output, EMU_POSTURE_HEADER, sizeof EMU_POSTURE_HEADER - 1)) {
            status = EMU_EXIT_DATA;
        } else if (options.adc && options.bench) {
            image->start_adc_bench();
            status = replay_adc(&session, &app, &output, image->adc_bench_row);
        } else if (options.adc) {
            status = replay_adc(&session, &app, &output, app_row);
        } else {
            status = image->replay_si(&session, &estimator, &output, &counts);
        }
        (void)sh_close(input);
    }
    if (output.failed) {
        host_error("write error", temp_path);
        status = EMU_EXIT_DATA;
    }
    if (!sh_close(output.handle) && status == EMU_EXIT_OK) {
        host_error("write error", temp_path);
        status = EMU_EXIT_DATA;
    }
    if (status == EMU_EXIT_OK && !sh_rename(temp_path, options.output)) {
        host_error("cannot rename the temporary output to it", options.output);
        status = EMU_EXIT_DATA;
    }
    if (status != EMU_EXIT_OK) {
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
        put_unsigned(true, counts.samples);
        sh_puts_stderr(" samples, ");
        put_unsigned(true, counts.rejected);
        sh_puts_stderr(" rejected, ");
        put_unsigned(true, counts.gyro_only);
        sh_puts_stderr(" gyro-only, ");
        put_unsigned(true, counts.restarts);
        sh_puts_stderr(" restarts\n");
    }
    if (options.bench) {
        if (options.adc) {
            image->print_adc_bench();
        } else {
            image->print_si_bench();
        }
    }
    return EMU_EXIT_OK;
}
