/* armpose-sim: replays a session CSV through the estimator and writes the posture CSV
 * (docs/host-simulator.md); with --adc, through the board application on the session's raw
 * ADC columns instead (replay/app_replay.h); with --adc-replay, through the board's
 * whole application loop on the host HAL (hal/host/host_hal.h), its CAN bus a pair of
 * candump logs or a SocketCAN interface. Run with --help for the options, formats and exit
 * codes. */
/* sigaction and clock_gettime are POSIX. */
#define _XOPEN_SOURCE 700

#include <errno.h>
#include <signal.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "app_replay.h"
#include "app_settings.h"
#include "armpose/calibration.h"
#include "calibration_file.h"
#include "armpose/estimator.h"
#include "host_hal.h"
#include "hal_storage.h"
#include "posture_writer.h"
#include "session_reader.h"
#include "sim_config.h"
#include "sim_options.h"
#include "sim_output.h"
#include "sim_text.h"

#define PROGRAM "armpose-sim"

enum {
    EXIT_SUCCESS_CODE = 0,
    EXIT_DATA_ERROR = 1, /* bad input file, I/O failure */
    EXIT_USAGE_ERROR = 2 /* command line or configuration */
};

#if defined(__GNUC__)
__attribute__((format(printf, 1, 2)))
#endif
static int
usage_error(const char *format, ...)
{
    va_list args;
    fputs(PROGRAM ": ", stderr);
    va_start(args, format);
    vfprintf(stderr, format, args);
    va_end(args);
    fputs("\nTry '" PROGRAM " --help'.\n", stderr);
    return EXIT_USAGE_ERROR;
}

/* ---------------------------------------------------------------------------------------
 * Run */

static double now_s(void)
{
    struct timespec ts;
    if (clock_gettime(CLOCK_MONOTONIC, &ts) != 0) {
        return 0.0;
    }
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* sim_output_close for a run that so far ends with status: the final status, a data error
 * for an output that could not be completed. */
static int output_close(sim_output_t *out, int status, int write_errno)
{
    bool complete = sim_output_close(out, status == EXIT_SUCCESS_CODE, write_errno);
    return status == EXIT_SUCCESS_CODE && !complete ? EXIT_DATA_ERROR : status;
}

/* EXIT_SUCCESS_CODE, or the usage error reported: writing the output would destroy an
 * input before (or while) it is read. */
static int refuse_output_on_input(const char *output_option, const char *output_path,
                                  const char *input_option, const char *input_path, int fd)
{
    if (!sim_output_is_input(output_path, fd)) {
        return EXIT_SUCCESS_CODE;
    }
    return usage_error("%s %s is the same file as %s %s: it would be overwritten", output_option,
                       sim_text_path(output_path), input_option, sim_text_path(input_path));
}

typedef struct {
    unsigned long samples;
    unsigned long rejected;
    unsigned long gyro_only;
    unsigned long restarts;
} counts_t;

/* The end of a replay loop: the reader's error, or the writer's. EXIT_SUCCESS_CODE or
 * EXIT_DATA_ERROR, with the message printed. */
static int finish_replay(const session_reader_t *reader, session_status_t status,
                         posture_writer_t *writer, const char *output_name)
{
    if (status == SESSION_ERROR) {
        fprintf(stderr, PROGRAM ": %s\n", session_reader_error(reader)->message);
        return EXIT_DATA_ERROR;
    }
    if (!posture_writer_flush(writer)) {
        fprintf(stderr, PROGRAM ": %s: write error: %s\n", output_name,
                strerror(writer->error_number));
        return EXIT_DATA_ERROR;
    }
    return EXIT_SUCCESS_CODE;
}

/* ADC mode: the command line's geometry as the application's settings, the rest default.
 * EXIT_SUCCESS_CODE, or the usage error already reported. */
static int start_application(const sim_options_t *options, app_replay_t *app)
{
    app_settings_t settings;
    app_settings_error_t error;
    estimator_config_t config;
    char fault[SIM_CONFIG_FAULT_MAX];

    app_settings_default(&settings);
    app_settings_take_geometry(&settings, &options->config);
    settings.handle_offset = options->config.handle_offset;
    /* The configuration the application's estimator will be given, checked by this build's
     * rules first: they name the option and the rule, and they include the fixed-point
     * build's limits, which the settings' own check does not know. */
    app_settings_apply(&settings, &config, NULL);
    if (sim_config_fault(&config, &options->given, fault) != NULL) {
        return usage_error("invalid configuration: %s", fault);
    }
    error = app_settings_validate(&settings);
    if (error != APP_SETTINGS_OK) {
        return usage_error("invalid configuration: %s", app_settings_error_string(error));
    }
    if (app_replay_init(app, &settings) != APP_OK) {
        return usage_error("invalid configuration: the application refused settings that "
                           "validate");
    }
    return EXIT_SUCCESS_CODE;
}

/* Streams every row through the estimator. EXIT_SUCCESS_CODE or EXIT_DATA_ERROR, with the
 * message already printed. */
static int replay(session_reader_t *reader, estimator_t *estimator, posture_writer_t *writer,
                  const char *output_name, counts_t *counts)
{
    session_row_t row;
    estimator_output_t output;
    double previous_t = 0.0;
    session_status_t status;

    while ((status = session_reader_next(reader, &row)) == SESSION_OK) {
        uint32_t flags;
        if (counts->samples > 0) {
            /* In double: t of a long session has too few float digits left for 1 ms. The
             * reader guarantees the difference is positive; it can only overflow a float
             * for absurd gaps, which restart the estimator anyway. */
            double dt = row.t - previous_t;
            row.sample.dt_s = dt < 1e30 ? (float)dt : 1e30f;
        }
        previous_t = row.t;
        flags = estimator_update(estimator, &row.sample, &output);
        counts->samples++;
        counts->rejected += (flags & ESTIMATOR_FLAG_INPUT_REJECTED) != 0;
        counts->gyro_only += (flags & ESTIMATOR_FLAG_GYRO_ONLY) != 0;
        counts->restarts += (flags & ESTIMATOR_FLAG_RESTARTED) != 0;
        if (!posture_writer_write(writer, row.t, &output)) {
            break;
        }
    }
    return finish_replay(reader, status, writer, output_name);
}

/* Opens --input and reads its header: EXIT_SUCCESS_CODE with *in and the reader open, or
 * the error reported and nothing left open. */
static int open_session(const sim_options_t *options, const char *output_option,
                        const char *output_path, session_mode_t mode, session_reader_t *reader,
                        FILE **in)
{
    const char *input_name = strcmp(options->input, "-") == 0 ? "<stdin>" : options->input;
    int status;
    *in = strcmp(options->input, "-") == 0 ? stdin : fopen(options->input, "rb");
    if (*in == NULL) {
        fprintf(stderr, PROGRAM ": %s: %s\n", sim_text_path(options->input), strerror(errno));
        return EXIT_DATA_ERROR;
    }
    /* Before anything is read: an output file given as the input would otherwise fail for
     * its columns and hide that the session is about to be overwritten. */
    status =
        refuse_output_on_input(output_option, output_path, "--input", options->input, fileno(*in));
    /* The header is read before the output is created: a wrong file fails without touching
     * the output directory. */
    if (status == EXIT_SUCCESS_CODE &&
        session_reader_open_mode(reader, *in, input_name, mode) != SESSION_OK) {
        fprintf(stderr, PROGRAM ": %s\n", session_reader_error(reader)->message);
        session_reader_close(reader);
        status = EXIT_DATA_ERROR;
    }
    if (status != EXIT_SUCCESS_CODE && *in != stdin) {
        (void)fclose(*in);
    }
    return status;
}

/* ADC mode: every row through the board application. */
static int replay_adc(session_reader_t *reader, app_replay_t *app, posture_writer_t *writer,
                      const char *output_name)
{
    session_row_t row;
    app_step_result_t result;
    session_status_t status;

    while ((status = session_reader_next(reader, &row)) == SESSION_OK) {
        app_replay_row(app, row.time_us, row.adc, row.sample.wrist_m, row.sample.hand, &result);
        if (!posture_writer_write(writer, row.t, &result.output)) {
            break;
        }
    }
    return finish_replay(reader, status, writer, output_name);
}

/* ---------------------------------------------------------------------------------------
 * Board modes (--adc-replay) */

static volatile sig_atomic_t stop_requested = 0;

static void on_stop_signal(int sig)
{
    (void)sig;
    stop_requested = 1;
}

/* Live mode: SIGINT and SIGTERM end the run cleanly. No SA_RESTART, so that a poll waiting
 * on the socket returns at once. */
static void arm_stop_handlers(void)
{
    static const int signals[] = {SIGINT, SIGTERM};
    sim_catch_signals(signals, sizeof signals / sizeof signals[0], on_stop_signal);
}

/* The CAN side of a board mode: the socket, or the input log and the output. */
typedef struct {
    host_can_socket_t *socket;
    host_can_log_t *log;
    sim_output_t out;
} board_bus_t;

/* EXIT_SUCCESS_CODE, or the usage error reported: --can-out is the robot's log, or one of
 * the storage's slot files (the session was compared before it was read). */
static int refuse_can_out_on_inputs(const sim_options_t *options, const host_can_log_t *log)
{
    int status = refuse_output_on_input("--can-out", options->can_out, "--can-in", options->can_in,
                                        host_can_log_input_fd(log));
    for (uint32_t slot = 0; slot < HAL_STORAGE_SLOTS && status == EXIT_SUCCESS_CODE; slot++) {
        if (sim_output_is_input(options->can_out, host_storage_fd(slot))) {
            status = usage_error("--can-out %s is the same file as --storage %s (its "
                                 "slot%u.bin): it would be overwritten",
                                 sim_text_path(options->can_out), sim_text_path(options->storage),
                                 (unsigned)slot);
        }
    }
    return status;
}

static int open_bus(const sim_options_t *options, board_bus_t *bus)
{
    char error[HOST_ERROR_MAX];
    if (options->can_iface != NULL) {
        host_socket_result_t result;
        bus->socket = host_can_socket_open(options->can_iface, &result, error);
        if (bus->socket == NULL) {
            fprintf(stderr, PROGRAM ": %s\n", error);
            return EXIT_USAGE_ERROR;
        }
        host_can_select(&host_can_socket_backend, bus->socket);
        host_can_set_reporting(options->can_iface, options->quiet);
        arm_stop_handlers();
        return EXIT_SUCCESS_CODE;
    }
    bus->log = host_can_log_open(options->can_in, host_sampling_first_time_us(), error);
    if (bus->log == NULL) {
        fprintf(stderr, PROGRAM ": %s\n", error);
        return EXIT_DATA_ERROR;
    }
    int status = refuse_can_out_on_inputs(options, bus->log);
    if (status != EXIT_SUCCESS_CODE) {
        return status;
    }
    /* Created only once both inputs have been read this far. */
    if (!sim_output_open(&bus->out, options->can_out)) {
        return EXIT_DATA_ERROR;
    }
    host_can_log_set_output(bus->log, bus->out.file);
    host_can_select(&host_can_log_backend, bus->log);
    host_can_set_reporting(host_can_log_interface(bus->log), options->quiet);
    return EXIT_SUCCESS_CODE;
}

/* Completes the output log and closes the bus. Returns the final status. */
static int close_bus(board_bus_t *bus, int status)
{
    status =
        output_close(&bus->out, status, bus->log != NULL ? host_can_log_write_error(bus->log) : 0);
    host_can_log_close(bus->log);
    host_can_socket_close(bus->socket);
    return status;
}

static int run_board(const sim_options_t *options)
{
    session_reader_t reader;
    char error[HOST_ERROR_MAX];
    board_bus_t bus = {NULL, NULL, SIM_OUTPUT_NONE};
    bool live = options->can_iface != NULL;
    int status = EXIT_SUCCESS_CODE;

    FILE *in = fopen(options->adc_replay, "rb");
    if (in == NULL) {
        fprintf(stderr, PROGRAM ": %s: %s\n", sim_text_path(options->adc_replay), strerror(errno));
        return EXIT_DATA_ERROR;
    }
    if (!live) {
        status = refuse_output_on_input("--can-out", options->can_out, "--adc-replay",
                                        options->adc_replay, fileno(in));
        if (status != EXIT_SUCCESS_CODE) {
            (void)fclose(in);
            return status;
        }
    }
    host_pacing_t pacing = {live ? HOST_PACE_LIVE : HOST_PACE_LOG, options->pace_timeout_ms,
                            options->start_timeout_ms};
    if (session_reader_open_mode(&reader, in, options->adc_replay, SESSION_MODE_ADC) !=
        SESSION_OK) {
        fprintf(stderr, PROGRAM ": %s\n", session_reader_error(&reader)->message);
        status = EXIT_DATA_ERROR;
    } else if (!host_sampling_open(&reader, &pacing, error)) {
        fprintf(stderr, PROGRAM ": %s\n", error);
        status = EXIT_DATA_ERROR;
    } else if (!host_storage_open(options->storage, error)) {
        fprintf(stderr, PROGRAM ": %s\n", error);
        status = EXIT_USAGE_ERROR;
    } else {
        status = open_bus(options, &bus);
    }
    if (status == EXIT_SUCCESS_CODE) {
        host_board_configure(options->quiet, live);
        host_app_config_t config = {
            .live = live,
            .quiet = options->quiet,
            .interface = options->can_iface,
            .geometry = options->geometry,
            .stop = &stop_requested,
            .log = bus.log,
        };
        status = host_app_run(&config);
    }
    status = close_bus(&bus, status);
    host_storage_close();
    session_reader_close(&reader);
    (void)fclose(in);
    return status;
}

/* The help on standard output: what could not be written is an error too, or a truncated
 * help (or none at all, > /dev/full) would look like success. */
static int print_help_checked(void)
{
    int error_number;
    errno = 0;
    sim_options_print_help(stdout);
    /* The write that failed set errno; a later flush with nothing left to write may not. */
    error_number = ferror(stdout) ? errno : 0;
    if (fflush(stdout) != 0 && error_number == 0) {
        error_number = errno;
    }
    if (ferror(stdout)) {
        fprintf(stderr, PROGRAM ": <stdout>: write error: %s\n",
                strerror(error_number != 0 ? error_number : EIO));
        return EXIT_DATA_ERROR;
    }
    return EXIT_SUCCESS_CODE;
}

/* The session modes (--input, with or without --adc). */
static int run_replay(const sim_options_t *options)
{
    static estimator_t estimator; /* large; no need for it on the stack */
    static app_replay_t app;
    session_reader_t reader;
    posture_writer_t writer;
    estimator_error_t init_error;
    counts_t counts = {0, 0, 0, 0};
    FILE *in = NULL;
    sim_output_t out = SIM_OUTPUT_NONE;
    double started;
    int status = EXIT_SUCCESS_CODE;
    char fault[SIM_CONFIG_FAULT_MAX];

    if (options->adc) {
        status = start_application(options, &app);
        if (status != EXIT_SUCCESS_CODE) {
            return status;
        }
    } else {
        if (sim_config_fault(&options->config, &options->given, fault) != NULL) {
            return usage_error("invalid configuration: %s", fault);
        }
        init_error = estimator_init(&estimator, &options->config);
        if (init_error != ESTIMATOR_OK) {
            return usage_error("invalid configuration: %s", estimator_error_string(init_error));
        }
    }

    started = now_s();
    status = open_session(options, "--output", options->output,
                          options->adc ? SESSION_MODE_ADC : SESSION_MODE_SI, &reader, &in);
    if (status != EXIT_SUCCESS_CODE) {
        return status;
    }

    if (!sim_output_open(&out, options->output)) {
        status = EXIT_DATA_ERROR;
    } else if (!posture_writer_open(&writer, out.file)) {
        fprintf(stderr, PROGRAM ": %s: %s\n", sim_output_name(&out), strerror(writer.error_number));
        posture_writer_close(&writer);
        status = EXIT_DATA_ERROR;
    } else {
        char name[SIM_TEXT_PATH];
        (void)snprintf(name, sizeof name, "%s", sim_output_name(&out));
        status = options->adc ? replay_adc(&reader, &app, &writer, name)
                              : replay(&reader, &estimator, &writer, name, &counts);
        posture_writer_close(&writer);
    }
    session_reader_close(&reader);
    if (in != stdin) {
        (void)fclose(in);
    }
    /* The writer reported its own write errors; those of the final flush and close are
     * reported here. */
    status = output_close(&out, status, 0);

    if (status == EXIT_SUCCESS_CODE) {
        double elapsed = now_s() - started;
        if (writer.nonfinite_values > 0) {
            /* Cannot happen with a correct estimator; say so loudly if it does. */
            fprintf(stderr, PROGRAM ": warning: %lu non-finite output values written as nan\n",
                    writer.nonfinite_values);
        }
        if (!options->quiet && options->adc) {
            /* The same text as the emulated target's (replay/app_replay.c), timing
             * aside: tests/python/test_target.py compares them. */
            char line[APP_REPLAY_SUMMARY_MAX];
            (void)app_replay_summary_counts(&app, line);
            fprintf(stderr, PROGRAM ": %s (%.2f s, %.0f samples/s)\n", line, elapsed,
                    elapsed > 0.0 ? (double)app.rows / elapsed : 0.0);
            (void)app_replay_summary_app(&app, line);
            fprintf(stderr, PROGRAM ": %s\n", line);
        } else if (!options->quiet) {
            fprintf(stderr,
                    PROGRAM ": %lu samples, %lu rejected, %lu gyro-only, %lu restarts"
                            " (%.2f s, %.0f samples/s)\n",
                    counts.samples, counts.rejected, counts.gyro_only, counts.restarts, elapsed,
                    elapsed > 0.0 ? (double)counts.samples / elapsed : 0.0);
        }
    }
#if defined(ARMPOSE_ARITH_FIXED) && defined(FX_COUNT_SATURATIONS)
    /* The sanitized fixed-point build: tests/python/test_fixed_build.py reads this. */
    fprintf(stderr, "fixed-point saturations: %lu\n", (unsigned long)fx_saturations);
#endif
    return status;
}

/* --calibrate: the session into the calibration's windows, the fit, the file. A poor fit
 * is reported with its reasons and writes nothing. */
static int run_calibrate(const sim_options_t *options)
{
    static calibration_t calibration; /* the windows: tens of kilobytes */
    calibration_result_t result;
    session_reader_t reader;
    session_row_t row;
    session_status_t read_status;
    sim_output_t out = SIM_OUTPUT_NONE;
    double previous_t = 0.0, started = now_s();
    unsigned long rows = 0;
    char fault[SIM_CONFIG_FAULT_MAX];
    FILE *in;
    int status;

    if (sim_config_fault(&options->config, &options->given, fault) != NULL) {
        return usage_error("invalid configuration: %s", fault);
    }
    if (calibration_initialise(&calibration, &options->config) != ESTIMATOR_OK) {
        return usage_error("invalid configuration");
    }
    status = open_session(options, "--calibration-out", options->calibration_out, SESSION_MODE_SI,
                          &reader, &in);
    if (status != EXIT_SUCCESS_CODE) {
        return status;
    }
    while ((read_status = session_reader_next(&reader, &row)) == SESSION_OK) {
        if (rows > 0) {
            double dt = row.t - previous_t;
            row.sample.dt_s = dt < 1e30 ? (float)dt : 1e30f;
        }
        previous_t = row.t;
        (void)calibration_add(&calibration, &row.sample);
        rows++;
    }
    if (read_status == SESSION_ERROR) {
        fprintf(stderr, PROGRAM ": %s\n", session_reader_error(&reader)->message);
        status = EXIT_DATA_ERROR;
    }
    session_reader_close(&reader);
    if (in != stdin) {
        (void)fclose(in);
    }
    if (status != EXIT_SUCCESS_CODE) {
        return status;
    }

    calibration_solve(&calibration, &result);
    if (!options->quiet || !calibration_good(&result)) {
        fprintf(stderr,
                PROGRAM ": calibration %s: %lu rows, %lu samples used (%.1f s), residual "
                        "%.3f mrad, %lu iterations, IMU %.2f ms behind the pose (%.2f s)\n",
                calibration_good(&result) ? "good" : "poor", rows,
                (unsigned long)result.samples_used, (double)calibration_collected_s(&calibration),
                1e3 * (double)result.residual_rad, (unsigned long)result.iterations,
                1e3 * (double)result.value.time_offset_s, now_s() - started);
    }
    for (uint32_t bit = 0; bit < CALIBRATION_REASON_COUNT; bit++) {
        if ((result.reasons & (1u << bit)) != 0u) {
            fprintf(stderr, PROGRAM ": %s %s\n", calibration_good(&result) ? "note:" : "poor:",
                    calibration_reason_text(1u << bit));
        }
    }
    if (!calibration_good(&result)) {
        fprintf(stderr, PROGRAM ": no calibration written to %s\n",
                sim_text_path(options->calibration_out));
        return EXIT_DATA_ERROR;
    }
    if (!sim_output_open(&out, options->calibration_out)) {
        return EXIT_DATA_ERROR;
    }
    status = calibration_file_write(out.file, &result) ? EXIT_SUCCESS_CODE : EXIT_DATA_ERROR;
    return output_close(&out, status, status == EXIT_SUCCESS_CODE ? 0 : errno);
}

int main(int argc, char **argv)
{
    sim_options_t options;
    sim_options_error_t error;
    int status = EXIT_SUCCESS_CODE;
    if (!sim_options_parse(argc, argv, &options, &error)) {
        if (error.usage) {
            status = usage_error("%s", error.message);
        } else {
            fprintf(stderr, PROGRAM ": %s\n", error.message);
            status = EXIT_DATA_ERROR;
        }
    } else if (options.help) {
        status = print_help_checked();
    } else if (options.adc_replay != NULL) {
        status = run_board(&options);
    } else if (options.calibrate) {
        status = run_calibrate(&options);
    } else {
        status = run_replay(&options);
    }
    /* Whatever went to standard output was reported where it was written. Standard error
     * cannot report its own failure, but a summary or message that was not written must
     * not end in success either. */
    if (status == EXIT_SUCCESS_CODE && (fflush(stderr) != 0 || ferror(stderr))) {
        status = EXIT_DATA_ERROR;
    }
    return status;
}
