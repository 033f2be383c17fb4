/* armpose-sim: replays a session CSV through the estimator and writes the posture CSV
 * (docs/host-simulator.md); with --adc, through the board application on the session's raw
 * ADC columns instead (replay/app_replay.h); with --adc-replay, through the board's
 * whole application loop on the host HAL (hal/host/host_hal.h), its CAN bus a pair of
 * candump logs or a SocketCAN interface. Run with --help for the options, formats and exit
 * codes. */
/* realpath is XSI. */
#define _XOPEN_SOURCE 700

#include <errno.h>
#include <fcntl.h>
#include <float.h>
#include <math.h>
#include <signal.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "app_replay.h"
#include "app_settings.h"
#include "calibration.h"
#include "calibration_file.h"
#include "estimator.h"
#include "host_hal.h"
#include "hal_storage.h"
#include "posture_writer.h"
#include "session_reader.h"
#include "sim_config.h"
#include "sim_text.h"

#define PROGRAM "armpose-sim"

enum {
    EXIT_SUCCESS_CODE = 0,
    EXIT_DATA_ERROR = 1,          /* bad input file, I/O failure */
    EXIT_USAGE_ERROR = 2          /* command line or configuration */
};

#define DEFAULT_PACE_TIMEOUT_MS 50u
#define DEFAULT_START_TIMEOUT_MS 10000u
#define MAX_TIMEOUT_MS 3600000u

typedef struct {
    const char *input;
    const char *output;
    bool quiet;
    bool help;
    bool adc;
    estimator_config_t config;
    /* The board modes (--adc-replay). */
    const char *adc_replay;
    const char *can_in;
    const char *can_out;
    const char *can_iface;
    const char *storage;
    uint32_t pace_timeout_ms;
    uint32_t start_timeout_ms;
    /* Calibration: --calibrate fits the session's parameters into calibration_out;
     * calibration_in sets the members no option gave. */
    bool calibrate;
    const char *calibration_out;
    const char *calibration_in;
    host_geometry_t geometry;     /* which geometry options were given */
    sim_options_given_t given;    /* which configuration options were given */
} options_t;

/* ---------------------------------------------------------------------------------------
 * Untrusted text in messages (sim_text.h): paths, option values. A few buffers in turn,
 * for the messages that show more than one. */

static const char *escaped(const char *text, size_t length, size_t size)
{
    static char buffers[4][SIM_TEXT_PATH];
    static unsigned next;
    char *out = buffers[next++ % 4u];
    return sim_text_escape(out, size < SIM_TEXT_PATH ? size : SIM_TEXT_PATH, text, length);
}

static const char *path_text(const char *path)
{
    return escaped(path, strlen(path), SIM_TEXT_PATH);
}

static const char *item_text(const char *text)
{
    return escaped(text, strlen(text), SIM_TEXT_SHORT);
}

/* ---------------------------------------------------------------------------------------
 * Temporary output: a path the signal handler can unlink, so an interrupted run leaves no
 * stray file next to the output. Written before the handler is armed, read only by it. */

static char temp_path[4096];
static volatile sig_atomic_t temp_exists = 0;

static void on_fatal_signal(int sig)
{
    if (temp_exists) {
        (void)unlink(temp_path); /* async-signal-safe */
    }
    (void)signal(sig, SIG_DFL);
    (void)raise(sig);
}

static void arm_signal_handlers(void)
{
    static const int signals[] = {SIGINT, SIGTERM, SIGHUP, SIGPIPE};
    struct sigaction action;
    size_t i;

    memset(&action, 0, sizeof action);
    action.sa_handler = on_fatal_signal;
    (void)sigemptyset(&action.sa_mask);
    for (i = 0; i < sizeof signals / sizeof signals[0]; i++) {
        (void)sigaction(signals[i], &action, NULL);
    }
}

static void remove_temp(void)
{
    if (temp_exists) {
        temp_exists = 0;
        (void)unlink(temp_path);
    }
}

/* ---------------------------------------------------------------------------------------
 * Command line */

static void print_help(FILE *out)
{
    estimator_config_t d;
    estimator_config_default(&d);
    /* In pieces: C99 only promises string literals of 4095 characters. */
    fputs("usage: " PROGRAM " --input SESSION.csv --output POSTURE.csv [--adc] [options]\n"
          "       " PROGRAM " --calibrate --input SESSION.csv --calibration-out CAL.json\n"
          "                   [options]\n"
          "       " PROGRAM " --adc-replay SESSION.csv --can-in ROBOT.log --can-out OUT.log\n"
          "                   [--storage DIR] [options]\n"
          "       " PROGRAM " --adc-replay SESSION.csv --can IFACE [--storage DIR]\n"
          "                   [options]\n"
          "\n"
          "Replays a recorded or simulated session through the arm posture estimator\n"
          "(one estimator update per row) and writes one posture row per session row.\n"
          "With --adc the board application runs instead, on the raw ADC columns.\n"
          "\n"
          "Options (a value may also be given as --option=VALUE):\n"
          "  --input PATH             session CSV to read; '-' reads standard input\n"
          "  --output PATH            posture CSV to write; '-' writes standard output.\n"
          "                           A file is written to PATH.tmp.XXXXXX beside it and\n"
          "                           renamed to PATH only on success; on any error it is\n"
          "                           removed and PATH is left as it was (through a\n"
          "                           symbolic link: the file it names). A device or FIFO\n"
          "                           (/dev/null, a pipe) is written directly, as is '-':\n"
          "                           a failed run may leave partial output there. An\n"
          "                           output that is the input file is refused.\n",
          out);
    fprintf(out,
            "  --upper-arm M            upper arm length l_u (default %g m)\n"
            "  --forearm M              forearm length l_f (default %g m)\n"
            "  --accel-a M              distance of accelerometer A from the shoulder\n"
            "                           centre down the humeral axis (default %g m)\n"
            "  --accel-b M              distance of accelerometer B (default %g m)\n"
            "  --accel-a-pos X,Y,Z      position of A in the upper-arm frame (m; z along the\n"
            "                           humerus towards the shoulder: --accel-a D is 0,0,-D);\n"
            "                           off the axis, the lever arm is compensated from the\n"
            "                           gyros. Excludes --accel-a; --accel-b-pos likewise\n"
            "  --shoulder X,Y,Z         shoulder centre in the robot base frame (default 0,0,0\n"
            "                           m): the wrist arrives in that frame\n"
            "  --mount Q0,Q1,Q2,Q3      board frame to upper-arm frame, unit quaternion,\n"
            "                           scalar first, v_arm = R(mount) v_board (default\n"
            "                           1,0,0,0); the sensors' columns are in board axes\n"
            "  --sensor-filter-hz ACC,GYRO\n"
            "                           corner frequencies of the sensors' first-order output\n"
            "                           filters, inverted before fusion (default %g,%g Hz);\n"
            "                           0 disables the inversion of that sensor, 0,0 both\n"
            "  --no-gate                disable the saturation gate (by default no attitude\n"
            "                           update while a sensor saturates or |g| is off)\n"
            "  --handle-offset Q0,Q1,Q2,Q3\n"
            "                           robot handle frame to hand frame, unit quaternion,\n"
            "                           scalar first: Q_H = hand * offset (default %g,%g,%g,%g)\n",
            (double)d.upper_arm_m, (double)d.forearm_m, (double)-d.accel_a_m.z,
            (double)-d.accel_b_m.z, (double)d.accel_filter_hz, (double)d.gyro_filter_hz,
            (double)d.handle_offset.w, (double)d.handle_offset.x, (double)d.handle_offset.y,
            (double)d.handle_offset.z);
    fputs("  --calibration FILE.json  a calibration (--calibrate's output): its upper arm,\n"
          "                           forearm, shoulder, mount and point positions for\n"
          "                           every one of them no option gives\n"
          "  --calibrate              fit the patient's parameters to the session (a minute\n"
          "                           of ordinary reaching; the options above are the start)\n"
          "                           and write them to --calibration-out FILE.json (written\n"
          "                           like --output); a poor fit prints its reasons, writes\n"
          "                           nothing and exits 1\n"
          "  --adc                    ADC mode: run the board application (sensor front\n"
          "                           end, supervision, estimator; firmware/app/app.h) on\n"
          "                           the session's adc_* count sums; see below\n"
          "  --adc-replay PATH        board mode: the board's whole loop on the ADC rows of\n"
          "                           session PATH, with CAN from --can-in/--can-out (log\n"
          "                           mode) or --can (live mode); see below, with\n"
          "                           --can-in, --can-out, --can, --storage, --pace-timeout\n"
          "                           and --start-timeout\n"
          "  --quiet                  no summary on standard error\n"
          "  -h, --help               this text\n"
          "Option values must be finite numbers; each option may be given once.\n"
          "\n"
          "Session file (input): CSV; '#' comment lines and blank lines before one header\n"
          "row, then one row per sample, LF or CRLF line ends. Columns are found by name in\n"
          "any order; other columns are ignored. Required (without --adc):\n"
          "  t (s, strictly increasing), gyro_x gyro_y gyro_z (rad/s, body rates),\n"
          "  acc_a_x acc_a_y acc_a_z acc_b_x acc_b_y acc_b_z (m/s^2, specific force at A\n"
          "  and B), wrist_x wrist_y wrist_z (m, base frame), hand_q0..hand_q3 (robot\n"
          "  handle orientation, scalar first). Each sample's dt is its t minus the\n"
          "  previous t. nan or inf in a sensor column is not a file error: the estimator\n"
          "  rejects that sample, repeats the last posture and sets flag 64.\n"
          "\n"
          "Posture file (output): CSV header\n"
          "  " "t,qs0,qs1,qs2,qs3,qe0,qe1,qe2,qe3,qw0,qw1,qw2,qw3,theta1,...,theta7,\n"
          "  bias_x,bias_y,bias_z,flags\n"
          "  t with 6 decimals; quaternions (upper arm in base, forearm in upper arm, hand\n"
          "  in forearm), joint angles (rad) and gyro bias (rad/s) with 9; flags is the\n"
          "  estimator's status word: 1 initialising, 2 tracking, 4 gyro-only (gate),\n"
          "  8 wrist out of reach, 16/32 theta2/theta6 near gimbal lock, 64 input rejected,\n"
          "  128 accelerometer saturated, 256 gyro saturated, 512 restarted (a gap, or\n"
          "  a filter state that was not a pose), 1024 robot pose stale (gyro-only; the\n"
          "  application's modes only), 2048 model mismatch (the measurements stopped\n"
          "  fitting the model: a slipped band, a moved shoulder).\n"
          "\n",
          out);
    fputs("ADC mode (--adc): each row is one ADC frame of the reference board. Required\n"
          "columns: t (s, strictly increasing, 0 <= t < 2^53 us), wrist_x wrist_y\n"
          "wrist_z, hand_q0..hand_q3 and the 14 count sums, in ADC scan order:\n"
          "  adc_acc_a_x adc_acc_a_y adc_acc_a_z adc_acc_a_x2 adc_acc_b_x adc_acc_b_y\n"
          "  adc_acc_b_z adc_acc_b_x2 adc_gyro_x adc_gyro_y adc_gyro_z adc_gyro_ref_x\n"
          "  adc_gyro_ref_y adc_gyro_ref_z\n"
          "each the sum of 4 12-bit conversions, written as decimal digits, at most\n"
          "4294967295 (anything else is a data error). The SI sensor columns are not\n"
          "read. Row i (from 0) is frame i+1 at t rounded to the microsecond; the row's\n"
          "robot pose is given to the application at the same time, just before the\n"
          "frame. The geometry options (--shoulder, --mount and the point positions too),\n"
          "--calibration and --handle-offset set the application's settings (the rest\n"
          "are its defaults); --sensor-filter-hz and --no-gate are refused,\n"
          "since the application always runs the estimator's own filter and gate. The\n"
          "posture rows are the application's output, flags its estimator's status word\n"
          "(repeated with the posture while the estimator does not run); channel faults\n"
          "and the application's state are not in the file but in the summary.\n"
          "\n"
          "At the end a summary (samples, rejected, gyro-only, restarts; with --adc also\n"
          "the application's final state, faults and counters) goes to standard error.\n"
          "\n"
          "A NUL byte in any input file is an error of its line. File names, option values\n"
          "and text from the files are printed with control characters escaped (\\xHH).\n"
          "\n"
          "Exit status: 0 success; 1 data or I/O error (the message names FILE:LINE and\n"
          "the column), a write error on any output, standard output and error included;\n"
          "2 usage or configuration error (the option, its value and the rule it breaks).\n"
          "\n",
          out);
    fputs("Board modes (--adc-replay PATH): the board's application loop\n"
          "(firmware/app/app_loop.h: settings from storage, CAN receive, sampling, estimator,\n"
          "posture and status frames, configuration requests) runs on the ADC rows of\n"
          "session PATH (columns as in ADC mode) over the host's HAL (hal/host/).\n"
          "No posture CSV: the board's output is its CAN frames (firmware/can/armpose.dbc).\n"
          "  --can-in PATH            log mode: the frames the board receives (robot hand\n"
          "                           poses, configuration requests), a candump -L log:\n"
          "                           lines \"(SEC.USEC) IFACE ID#DATA\", e.g.\n"
          "                           (1700000000.001000) vcan0 100#0011223344556677;\n"
          "                           lines not starting with '(' are skipped, as canplayer\n"
          "                           does; it must be a file (it is read twice)\n"
          "  --can-out PATH           log mode: the frames the board sends, as a candump -L\n"
          "                           log at the virtual time, with the input's first\n"
          "                           interface name (vcan0 if it has no frame; escaped);\n"
          "                           written like --output ('-': standard output); an\n"
          "                           input file or a --storage slot is refused\n"
          "  --can IFACE              live mode: a SocketCAN raw socket on IFACE (vcan0,\n"
          "                           can0...), receive filters as the board's, error\n"
          "                           frames on, non-blocking transmit\n"
          "  --storage DIR            the configuration flash: DIR/slot0.bin and\n"
          "                           DIR/slot1.bin, 16 KiB each, created erased (DIR too,\n"
          "                           one level); default: RAM, erased at every start\n"
          "  --pace-timeout MS        live mode: after MS ms of real time without a complete\n"
          "                           hand pose, release frames at 1 kHz (default 50)\n"
          "  --start-timeout MS       live mode: the same before the first pose (default\n"
          "                           10000)\n"
          "The geometry options, --calibration and --handle-offset replace those settings\n"
          "the board booted with (storage or defaults), as if booted with them; they are\n"
          "not saved.\n"
          "--sensor-filter-hz and --no-gate are refused, as with --adc; so are --input,\n"
          "--output and --adc.\n"
          "\n"
          "Time: row i (from 0) is ADC frame i+1 at t_i, t in whole microseconds. The\n"
          "board's clock is virtual: the time of the last frame released, t_0 before the\n"
          "first, so a pose received before frame i is stamped t_{i-1}; sent frames carry\n"
          "it in --can-out.\n"
          "Log mode: before frame i is released, every input frame whose aligned time is\n"
          "<= t_i is received, in the log's order (timestamps must not go backwards).\n"
          "Aligned time = log time - T + t_0, T the log time of the first hand pose frame\n"
          "(0x100 or 0x101) in the log, or of its first frame if it has none: the robot's\n"
          "first pose meets the first row. Frames after the last row are not received.\n"
          "Extended, remote and CAN FD frames and identifiers other than the three the\n"
          "board's filters take (0x080, 0x100, 0x101) are dropped as the filters would;\n"
          "error frames (candump's 8-digit 2xxxxxxx identifiers) change the bus status as\n"
          "on a live bus.\n",
          out);
    fputs("Live mode: frame i is released once a complete hand pose has been received\n"
          "since frame i-1 was (the frames behind that pose wait for the next frame), or by\n"
          "the timeouts above, so that a silent robot gives a pose fault, not a stall.\n"
          "With one complete pose per row at the row's t and other frames strictly between\n"
          "rows, both modes send the same frames. \"" PROGRAM ": ready on IFACE\" goes to\n"
          "standard error (with --quiet too) once the socket is bound and filtered. Error\n"
          "frames count; bus-off and error-passive are the board's CAN status (StatusFaults).\n"
          "\n"
          "Both modes end after the last row, once the transmit queue is empty; live mode\n"
          "also on SIGINT or SIGTERM, cleanly (summary, exit 0). The summary adds the loop's\n"
          "counters, CAN counters and rejects by reason (the StatusCounters figures), the\n"
          "pacing, and the virtual watchdog (a lapse beyond its timeout in virtual time is\n"
          "reported and counted; it never resets) and fault LED. Fault LED and bus state\n"
          "changes are reported as they happen, unless --quiet.\n"
          "Exit status 2 also for a CAN interface that is missing, down or not CAN, a kernel\n"
          "without SocketCAN (AF_CAN), and a --storage slot file of the wrong size.\n",
          out);
}

#if defined(__GNUC__)
__attribute__((format(printf, 1, 2)))
#endif
static int usage_error(const char *format, ...)
{
    va_list args;
    fputs(PROGRAM ": ", stderr);
    va_start(args, format);
    vfprintf(stderr, format, args);
    va_end(args);
    fputs("\nTry '" PROGRAM " --help'.\n", stderr);
    return EXIT_USAGE_ERROR;
}

/* Exactly `count` comma-separated finite numbers that also fit a float. */
static bool parse_floats(const char *text, float *values, size_t count)
{
    const char *p = text;
    size_t i;
    for (i = 0; i < count; i++) {
        char *end = NULL;
        double value;
        /* strtod would skip leading white space and accept an empty field as 0 via no
         * conversion; both are refused. */
        if (*p == '\0' || *p == ',' || *p == ' ' || (*p >= '\t' && *p <= '\r')) {
            return false;
        }
        errno = 0;
        value = strtod(p, &end);
        if (end == p || !isfinite(value) || fabs(value) > (double)FLT_MAX) {
            return false;
        }
        values[i] = (float)value;
        p = end;
        if (i + 1 < count) {
            if (*p != ',') {
                return false;
            }
            p++;
        }
    }
    return *p == '\0';
}

/* Whole milliseconds 1..MAX_TIMEOUT_MS, digits only. */
static bool parse_milliseconds(const char *text, uint32_t *ms)
{
    uint32_t value = 0;
    if (*text == '\0') {
        return false;
    }
    for (const char *p = text; *p != '\0'; p++) {
        if (*p < '0' || *p > '9') {
            return false;
        }
        value = value * 10u + (uint32_t)(*p - '0');
        if (value > MAX_TIMEOUT_MS) {
            return false;
        }
    }
    if (value == 0u) {
        return false;
    }
    *ms = value;
    return true;
}

typedef enum {
    OPT_INPUT,
    OPT_OUTPUT,
    OPT_UPPER_ARM,
    OPT_FOREARM,
    OPT_ACCEL_A,
    OPT_ACCEL_B,
    OPT_ACCEL_A_POS,
    OPT_ACCEL_B_POS,
    OPT_SHOULDER,
    OPT_MOUNT,
    OPT_SENSOR_FILTER,
    OPT_NO_GATE,
    OPT_HANDLE_OFFSET,
    OPT_ADC,
    OPT_ADC_REPLAY,
    OPT_CAN_IN,
    OPT_CAN_OUT,
    OPT_CAN,
    OPT_STORAGE,
    OPT_PACE_TIMEOUT,
    OPT_START_TIMEOUT,
    OPT_CALIBRATE,
    OPT_CALIBRATION_OUT,
    OPT_CALIBRATION,
    OPT_QUIET,
    OPT_HELP,
    OPT_COUNT
} option_id_t;

static const struct {
    const char *name;
    bool takes_value;
    const char *value_name;
} option_table[OPT_COUNT] = {
    [OPT_INPUT] = {"--input", true, "PATH"},
    [OPT_OUTPUT] = {"--output", true, "PATH"},
    [OPT_UPPER_ARM] = {"--upper-arm", true, "M"},
    [OPT_FOREARM] = {"--forearm", true, "M"},
    [OPT_ACCEL_A] = {"--accel-a", true, "M"},
    [OPT_ACCEL_B] = {"--accel-b", true, "M"},
    [OPT_ACCEL_A_POS] = {"--accel-a-pos", true, "X,Y,Z"},
    [OPT_ACCEL_B_POS] = {"--accel-b-pos", true, "X,Y,Z"},
    [OPT_SHOULDER] = {"--shoulder", true, "X,Y,Z"},
    [OPT_MOUNT] = {"--mount", true, "Q0,Q1,Q2,Q3"},
    [OPT_SENSOR_FILTER] = {"--sensor-filter-hz", true, "ACC,GYRO"},
    [OPT_NO_GATE] = {"--no-gate", false, NULL},
    [OPT_HANDLE_OFFSET] = {"--handle-offset", true, "Q0,Q1,Q2,Q3"},
    [OPT_ADC] = {"--adc", false, NULL},
    [OPT_ADC_REPLAY] = {"--adc-replay", true, "PATH"},
    [OPT_CAN_IN] = {"--can-in", true, "PATH"},
    [OPT_CAN_OUT] = {"--can-out", true, "PATH"},
    [OPT_CAN] = {"--can", true, "IFACE"},
    [OPT_STORAGE] = {"--storage", true, "DIR"},
    [OPT_PACE_TIMEOUT] = {"--pace-timeout", true, "MS"},
    [OPT_START_TIMEOUT] = {"--start-timeout", true, "MS"},
    [OPT_CALIBRATE] = {"--calibrate", false, NULL},
    [OPT_CALIBRATION_OUT] = {"--calibration-out", true, "PATH"},
    [OPT_CALIBRATION] = {"--calibration", true, "FILE.json"},
    [OPT_QUIET] = {"--quiet", false, NULL},
    [OPT_HELP] = {"--help", false, NULL},
};

/* The combinations of the board modes. EXIT_SUCCESS_CODE, or the usage error reported. */
static int check_board_options(const options_t *options, const bool seen[OPT_COUNT])
{
    static const option_id_t other_modes[] = {OPT_INPUT, OPT_OUTPUT, OPT_ADC};
    static const option_id_t not_in_app[] = {OPT_SENSOR_FILTER, OPT_NO_GATE};
    size_t i;
    for (i = 0; i < sizeof other_modes / sizeof other_modes[0]; i++) {
        if (seen[other_modes[i]]) {
            return usage_error("%s cannot be used with --adc-replay: the board modes read the "
                               "session given to --adc-replay and send CAN frames, no posture "
                               "CSV", option_table[other_modes[i]].name);
        }
    }
    for (i = 0; i < sizeof not_in_app / sizeof not_in_app[0]; i++) {
        if (seen[not_in_app[i]]) {
            return usage_error("%s cannot be used with --adc-replay: the application always "
                               "runs the estimator's own filter inversion and gate",
                               option_table[not_in_app[i]].name);
        }
    }
    bool live = seen[OPT_CAN];
    bool log = seen[OPT_CAN_IN] || seen[OPT_CAN_OUT];
    if (live && log) {
        return usage_error("--can (live bus) and --can-in/--can-out (log files) exclude each "
                           "other");
    }
    if (!live && !log) {
        return usage_error("--adc-replay needs a bus: --can-in LOG --can-out LOG, or --can "
                           "IFACE");
    }
    if (log && options->can_in == NULL) {
        return usage_error("--can-out needs --can-in: the log of the frames the board "
                           "receives");
    }
    if (log && options->can_out == NULL) {
        return usage_error("--can-in needs --can-out: where the frames the board sends go");
    }
    if (log && strcmp(options->can_in, "-") == 0) {
        return usage_error("--can-in: a file, not standard input (the log is read twice)");
    }
    if (!live && (seen[OPT_PACE_TIMEOUT] || seen[OPT_START_TIMEOUT])) {
        return usage_error("%s applies to the live mode (--can) only",
                           option_table[seen[OPT_PACE_TIMEOUT] ? OPT_PACE_TIMEOUT
                                                               : OPT_START_TIMEOUT].name);
    }
    return EXIT_SUCCESS_CODE;
}

/* --calibration FILE.json: its parameters for every member no option gave. A file that
 * cannot be read or parsed is a data error; values the estimator refuses are a
 * configuration error naming the file, not an option. */
static int apply_calibration_file(options_t *options, const bool seen[OPT_COUNT])
{
    calibration_parameters_t p;
    estimator_config_t alone;
    estimator_config_fault_t fault;
    char error[CALIBRATION_FILE_ERROR_MAX];
    FILE *in = fopen(options->calibration_in, "rb");
    bool read;
    if (in == NULL) {
        fprintf(stderr, PROGRAM ": %s: %s\n", path_text(options->calibration_in),
                strerror(errno));
        return EXIT_DATA_ERROR;
    }
    read = calibration_file_read(in, &p, error);
    (void)fclose(in);
    if (!read) {
        fprintf(stderr, PROGRAM ": %s: %s\n", path_text(options->calibration_in), error);
        return EXIT_DATA_ERROR;
    }
    estimator_config_default(&alone);
    calibration_apply(&p, &alone);
    if (estimator_validate(&alone, &fault) != ESTIMATOR_OK) {
        return usage_error("%s: %s %s", path_text(options->calibration_in),
                           fault.field != NULL ? fault.field : "",
                           fault.rule != NULL ? fault.rule : estimator_error_string(fault.error));
    }
    if (!seen[OPT_UPPER_ARM]) {
        options->config.upper_arm_m = p.upper_arm_m;
    }
    if (!seen[OPT_FOREARM]) {
        options->config.forearm_m = p.forearm_m;
    }
    if (!seen[OPT_SHOULDER]) {
        options->config.shoulder_m = p.shoulder_m;
    }
    if (!seen[OPT_MOUNT]) {
        options->config.mount = p.mount;
    }
    if (!seen[OPT_ACCEL_A] && !seen[OPT_ACCEL_A_POS]) {
        options->config.accel_a_m = p.accel_a_m;
    }
    if (!seen[OPT_ACCEL_B] && !seen[OPT_ACCEL_B_POS]) {
        options->config.accel_b_m = p.accel_b_m;
    }
    return EXIT_SUCCESS_CODE;
}

/* The board modes lay what the command line and the calibration file set over the settings
 * the board booted with; every other member keeps the board's value. */
static void fill_geometry(options_t *options, const bool seen[OPT_COUNT])
{
    host_geometry_t *g = &options->geometry;
    const estimator_config_t *c = &options->config;
    bool from_file = options->calibration_in != NULL;
    g->upper_arm_given = seen[OPT_UPPER_ARM] || from_file;
    g->forearm_given = seen[OPT_FOREARM] || from_file;
    g->accel_a_given = seen[OPT_ACCEL_A] || seen[OPT_ACCEL_A_POS] || from_file;
    g->accel_b_given = seen[OPT_ACCEL_B] || seen[OPT_ACCEL_B_POS] || from_file;
    g->shoulder_given = seen[OPT_SHOULDER] || from_file;
    g->mount_given = seen[OPT_MOUNT] || from_file;
    g->handle_offset_given = seen[OPT_HANDLE_OFFSET];
    g->upper_arm_m = c->upper_arm_m;
    g->forearm_m = c->forearm_m;
    g->accel_a_m = c->accel_a_m;
    g->accel_b_m = c->accel_b_m;
    g->shoulder_m = c->shoulder_m;
    g->mount = c->mount;
    g->handle_offset = c->handle_offset;
    g->options = options->given;
}

/* EXIT_SUCCESS_CODE, or the exit status of a usage error already reported. */
static int parse_options(int argc, char **argv, options_t *options)
{
    bool seen[OPT_COUNT] = {false};
    int i;

    memset(options, 0, sizeof *options);
    estimator_config_default(&options->config);
    options->pace_timeout_ms = DEFAULT_PACE_TIMEOUT_MS;
    options->start_timeout_ms = DEFAULT_START_TIMEOUT_MS;

    for (i = 1; i < argc; i++) {
        const char *arg = argv[i];
        const char *value = NULL;
        size_t name_length;
        unsigned id;
        float numbers[4];

        if (strcmp(arg, "-h") == 0) {
            arg = "--help";
        }
        if (strncmp(arg, "--", 2) != 0 || arg[2] == '\0') {
            return usage_error("unexpected argument '%s' (options start with --)",
                               item_text(arg));
        }
        name_length = strcspn(arg, "=");
        for (id = 0; id < OPT_COUNT; id++) {
            if (strlen(option_table[id].name) == name_length &&
                strncmp(option_table[id].name, arg, name_length) == 0) {
                break;
            }
        }
        if (id == OPT_COUNT) {
            return usage_error("unknown option '%s'",
                               escaped(arg, name_length, SIM_TEXT_SHORT));
        }
        if (seen[id]) {
            return usage_error("%s given more than once", option_table[id].name);
        }
        seen[id] = true;
        if (option_table[id].takes_value) {
            if (arg[name_length] == '=') {
                value = arg + name_length + 1;
            } else if (i + 1 < argc) {
                value = argv[++i];
            } else {
                return usage_error("%s needs a value (%s)", option_table[id].name,
                                   option_table[id].value_name);
            }
        } else if (arg[name_length] == '=') {
            return usage_error("%s takes no value", option_table[id].name);
        }

        switch ((option_id_t)id) {
        case OPT_INPUT:
        case OPT_OUTPUT:
            if (value[0] == '\0') {
                return usage_error("%s: empty path", option_table[id].name);
            }
            if (id == OPT_INPUT) {
                options->input = value;
            } else {
                options->output = value;
            }
            break;
        case OPT_UPPER_ARM:
        case OPT_FOREARM:
        case OPT_ACCEL_A:
        case OPT_ACCEL_B:
            if (!parse_floats(value, numbers, 1)) {
                return usage_error("%s: not a finite number: '%s'", option_table[id].name,
                                   item_text(value));
            }
            if (id == OPT_UPPER_ARM) {
                options->config.upper_arm_m = numbers[0];
            } else if (id == OPT_FOREARM) {
                options->config.forearm_m = numbers[0];
            } else if (id == OPT_ACCEL_A) {
                options->config.accel_a_m = (vec3_t){0.0f, 0.0f, -numbers[0]};
            } else {
                options->config.accel_b_m = (vec3_t){0.0f, 0.0f, -numbers[0]};
            }
            break;
        case OPT_ACCEL_A_POS:
        case OPT_ACCEL_B_POS:
        case OPT_SHOULDER:
            if (!parse_floats(value, numbers, 3)) {
                return usage_error("%s: expected three finite numbers X,Y,Z, got '%s'",
                                   option_table[id].name, item_text(value));
            }
            *(id == OPT_ACCEL_A_POS   ? &options->config.accel_a_m
              : id == OPT_ACCEL_B_POS ? &options->config.accel_b_m
                                      : &options->config.shoulder_m) =
                (vec3_t){numbers[0], numbers[1], numbers[2]};
            break;
        case OPT_MOUNT:
            if (!parse_floats(value, numbers, 4)) {
                return usage_error("%s: expected four finite numbers Q0,Q1,Q2,Q3, got '%s'",
                                   option_table[id].name, item_text(value));
            }
            options->config.mount = (quat_t){numbers[0], numbers[1], numbers[2], numbers[3]};
            break;
        case OPT_SENSOR_FILTER:
            if (!parse_floats(value, numbers, 2)) {
                return usage_error("%s: expected two finite numbers ACC,GYRO, got '%s'",
                                   option_table[id].name, item_text(value));
            }
            options->config.accel_filter_hz = numbers[0];
            options->config.gyro_filter_hz = numbers[1];
            break;
        case OPT_HANDLE_OFFSET:
            if (!parse_floats(value, numbers, 4)) {
                return usage_error("%s: expected four finite numbers Q0,Q1,Q2,Q3, got '%s'",
                                   option_table[id].name, item_text(value));
            }
            options->config.handle_offset =
                (quat_t){numbers[0], numbers[1], numbers[2], numbers[3]};
            break;
        case OPT_NO_GATE:
            options->config.gate_enabled = false;
            break;
        case OPT_ADC:
            options->adc = true;
            break;
        case OPT_ADC_REPLAY:
        case OPT_CAN_IN:
        case OPT_CAN_OUT:
        case OPT_STORAGE:
            if (value[0] == '\0') {
                return usage_error("%s: empty path", option_table[id].name);
            }
            if (id == OPT_ADC_REPLAY) {
                options->adc_replay = value;
            } else if (id == OPT_CAN_IN) {
                options->can_in = value;
            } else if (id == OPT_CAN_OUT) {
                options->can_out = value;
            } else {
                options->storage = value;
            }
            break;
        case OPT_CAN:
            if (value[0] == '\0' || strlen(value) >= HOST_CAN_IFACE_MAX) {
                return usage_error("--can: an interface name has 1 to %u characters, got '%s'",
                                   HOST_CAN_IFACE_MAX - 1u, item_text(value));
            }
            options->can_iface = value;
            break;
        case OPT_PACE_TIMEOUT:
        case OPT_START_TIMEOUT: {
            uint32_t *ms = id == OPT_PACE_TIMEOUT ? &options->pace_timeout_ms
                                                  : &options->start_timeout_ms;
            if (!parse_milliseconds(value, ms)) {
                return usage_error("%s: expected whole milliseconds 1..%u, got '%s'",
                                   option_table[id].name, MAX_TIMEOUT_MS, item_text(value));
            }
            break;
        }
        case OPT_CALIBRATE:
            options->calibrate = true;
            break;
        case OPT_CALIBRATION_OUT:
        case OPT_CALIBRATION:
            if (value[0] == '\0') {
                return usage_error("%s: empty path", option_table[id].name);
            }
            *(id == OPT_CALIBRATION ? &options->calibration_in : &options->calibration_out) =
                value;
            break;
        case OPT_QUIET:
            options->quiet = true;
            break;
        case OPT_HELP:
            options->help = true;
            break;
        case OPT_COUNT:
            break;
        }
    }
    options->given = (sim_options_given_t){
        .upper_arm = seen[OPT_UPPER_ARM],
        .forearm = seen[OPT_FOREARM],
        .accel_a = seen[OPT_ACCEL_A],
        .accel_b = seen[OPT_ACCEL_B],
        .accel_a_pos = seen[OPT_ACCEL_A_POS],
        .accel_b_pos = seen[OPT_ACCEL_B_POS],
        .shoulder = seen[OPT_SHOULDER],
        .mount = seen[OPT_MOUNT],
        .handle_offset = seen[OPT_HANDLE_OFFSET],
        .sensor_filter = seen[OPT_SENSOR_FILTER],
        .no_gate = seen[OPT_NO_GATE],
        .calibration_file = options->calibration_in,
    };
    if (options->help) {
        return EXIT_SUCCESS_CODE;
    }
    if ((seen[OPT_ACCEL_A] && seen[OPT_ACCEL_A_POS]) || (seen[OPT_ACCEL_B] && seen[OPT_ACCEL_B_POS])) {
        bool a_clash = seen[OPT_ACCEL_A] && seen[OPT_ACCEL_A_POS];
        return usage_error("%s and %s exclude each other: a distance down the axis, or a "
                           "position", a_clash ? "--accel-a" : "--accel-b",
                           a_clash ? "--accel-a-pos" : "--accel-b-pos");
    }
    if (options->calibration_in != NULL) {
        int status = apply_calibration_file(options, seen);
        if (status != EXIT_SUCCESS_CODE) {
            return status;
        }
    }
    fill_geometry(options, seen);
    if (options->adc_replay != NULL) {
        if (seen[OPT_CALIBRATE] || seen[OPT_CALIBRATION_OUT]) {
            return usage_error("%s cannot be used with --adc-replay",
                               option_table[seen[OPT_CALIBRATE] ? OPT_CALIBRATE
                                                                : OPT_CALIBRATION_OUT].name);
        }
        return check_board_options(options, seen);
    }
    static const option_id_t board_only[] = {OPT_CAN_IN, OPT_CAN_OUT, OPT_CAN, OPT_STORAGE,
                                             OPT_PACE_TIMEOUT, OPT_START_TIMEOUT};
    for (i = 0; i < (int)(sizeof board_only / sizeof board_only[0]); i++) {
        if (seen[board_only[i]]) {
            return usage_error("%s needs --adc-replay SESSION.csv (the board modes)",
                               option_table[board_only[i]].name);
        }
    }
    if (options->adc) {
        /* The application's settings have no field for these: silently ignoring one would
         * replay something other than what was asked for. */
        static const option_id_t not_with_adc[] = {OPT_SENSOR_FILTER, OPT_NO_GATE};
        for (i = 0; i < (int)(sizeof not_with_adc / sizeof not_with_adc[0]); i++) {
            if (seen[not_with_adc[i]]) {
                return usage_error("%s cannot be used with --adc: the application always runs "
                                   "the estimator's own filter inversion and gate",
                                   option_table[not_with_adc[i]].name);
            }
        }
    }
    if (options->calibrate || seen[OPT_CALIBRATION_OUT]) {
        if (!options->calibrate) {
            return usage_error("--calibration-out needs --calibrate");
        }
        if (options->adc || seen[OPT_OUTPUT]) {
            return usage_error("--calibrate writes a calibration, not postures: %s cannot be "
                               "used with it", options->adc ? "--adc" : "--output");
        }
        if (options->input == NULL || options->calibration_out == NULL) {
            return usage_error("--calibrate needs --input SESSION.csv and --calibration-out "
                               "FILE.json");
        }
        return EXIT_SUCCESS_CODE;
    }
    if (options->input == NULL) {
        return usage_error("--input is required");
    }
    if (options->output == NULL) {
        return usage_error("--output is required");
    }
    return EXIT_SUCCESS_CODE;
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

/* Opens the temporary output beside `path`: same directory, so the final rename is atomic
 * and cannot cross file systems. */
static FILE *open_temp_output(const char *path)
{
    int fd;
    mode_t mask;
    FILE *file;
    int n = snprintf(temp_path, sizeof temp_path, "%s.tmp.XXXXXX", path);

    if (n < 0 || (size_t)n >= sizeof temp_path) {
        errno = ENAMETOOLONG;
        return NULL;
    }
    fd = mkstemp(temp_path);
    if (fd < 0) {
        return NULL;
    }
    temp_exists = 1;
    /* mkstemp creates the file 0600; the output should get the permissions any other
     * newly created file would. */
    mask = umask(0);
    (void)umask(mask);
    (void)fchmod(fd, (mode_t)(0666 & ~mask));
    file = fdopen(fd, "wb");
    if (file == NULL) {
        int saved = errno;
        (void)close(fd);
        remove_temp();
        errno = saved;
    }
    return file;
}

/* ---------------------------------------------------------------------------------------
 * Outputs. A regular file, or a new one, is written to a temporary file beside it and
 * renamed into place only on success, so that a failed run leaves the old file as it was.
 * Anything else that exists (a device such as /dev/null, a FIFO, a terminal) is written
 * directly, as is standard output ('-'): a rename would replace the device node or the
 * FIFO by a regular file, and as root that is /dev/null gone for every program. A
 * symbolic link is followed: to a regular file, that file is replaced and the link kept
 * (/dev/stdout redirected to a file is such a link, in /dev); to anything else, it is
 * written directly. */

typedef enum {
    OUTPUT_STDOUT = 0,
    OUTPUT_DIRECT,
    OUTPUT_REPLACE
} output_kind_t;

typedef struct {
    const char *path;             /* as given */
    char *target;                 /* OUTPUT_REPLACE through a symbolic link: the file */
    output_kind_t kind;
    FILE *file;
} output_t;

static const char *output_name(const output_t *out)
{
    return out->kind == OUTPUT_STDOUT ? "<stdout>" : path_text(out->path);
}

/* How to write the path: OUTPUT_REPLACE (with *target set for a link to a regular file) or
 * OUTPUT_DIRECT; false with errno set for a path that cannot be an output. */
static bool output_kind_of(const char *path, output_kind_t *kind, char **target)
{
    struct stat link;
    struct stat info;
    *target = NULL;
    *kind = OUTPUT_REPLACE;
    /* Absent, a regular file, or a link to nothing: a new regular file takes its place. */
    if (lstat(path, &link) != 0 || S_ISREG(link.st_mode) || stat(path, &info) != 0) {
        return true;
    }
    if (S_ISDIR(info.st_mode)) {
        errno = EISDIR;
        return false;
    }
    if (S_ISREG(info.st_mode)) {
        *target = realpath(path, NULL);
        if (*target != NULL) {
            return true;
        }
    }
    *kind = OUTPUT_DIRECT;
    return true;
}

/* The path opened for writing as it is. No O_CREAT: a path that vanished since it was
 * looked at is not recreated here. A regular file reached this way (a link that could not
 * be resolved) is truncated, as the shell's > would. */
static FILE *open_direct(const char *path)
{
    struct stat info;
    FILE *file;
    int fd = open(path, O_WRONLY | O_NOCTTY);
    if (fd < 0) {
        return NULL;
    }
    if (fstat(fd, &info) != 0 || (S_ISREG(info.st_mode) && ftruncate(fd, 0) != 0) ||
        (file = fdopen(fd, "wb")) == NULL) {
        int saved = errno;
        (void)close(fd);
        errno = saved;
        return NULL;
    }
    return file;
}

/* Opens the output: true, or false with the message printed. */
static bool output_open(output_t *out, const char *path)
{
    out->path = path;
    out->target = NULL;
    out->file = NULL;
    if (strcmp(path, "-") == 0) {
        out->kind = OUTPUT_STDOUT;
        out->file = stdout;
        return true;
    }
    if (!output_kind_of(path, &out->kind, &out->target)) {
        fprintf(stderr, PROGRAM ": %s: %s\n", path_text(path), strerror(errno));
        return false;
    }
    if (out->kind == OUTPUT_DIRECT) {
        out->file = open_direct(path);
        if (out->file == NULL) {
            fprintf(stderr, PROGRAM ": %s: %s\n", path_text(path), strerror(errno));
            return false;
        }
        return true;
    }
    arm_signal_handlers();
    out->file = open_temp_output(out->target != NULL ? out->target : path);
    if (out->file == NULL) {
        fprintf(stderr, PROGRAM ": cannot create a temporary file beside %s: %s\n",
                path_text(out->target != NULL ? out->target : path), strerror(errno));
        free(out->target);
        out->target = NULL;
        return false;
    }
    return true;
}

/* Completes the output: flushed and closed, a replacement renamed into place only when
 * everything succeeded (and removed otherwise). write_errno: the errno of a write that
 * failed earlier, when the writer kept it (0: take what the flush says). Returns the final
 * status; a write error not yet reported is reported here. */
static int output_close(output_t *out, int status, int write_errno)
{
    bool failed;
    int error_number = write_errno;
    if (out->file == NULL) {
        return status;
    }
    if (out->kind == OUTPUT_STDOUT) {
        errno = 0;
        failed = fflush(stdout) != 0;
        failed = ferror(stdout) != 0 || failed;
    } else {
        failed = ferror(out->file) != 0;
        errno = 0;
        /* fclose reports what the last fflush could not: delayed write errors, disk full
         * on network file systems. Only then is the output complete. */
        if (fclose(out->file) != 0) {
            failed = true;
        }
    }
    out->file = NULL;
    if (error_number == 0) {
        error_number = errno != 0 ? errno : EIO;
    }
    if (failed && status == EXIT_SUCCESS_CODE) {
        fprintf(stderr, PROGRAM ": %s: write error: %s\n", output_name(out),
                strerror(error_number));
        status = EXIT_DATA_ERROR;
    }
    if (out->kind == OUTPUT_REPLACE) {
        const char *final = out->target != NULL ? out->target : out->path;
        if (status == EXIT_SUCCESS_CODE) {
            if (rename(temp_path, final) != 0) {
                fprintf(stderr, PROGRAM ": cannot rename %s to %s: %s\n", path_text(temp_path),
                        path_text(final), strerror(errno));
                status = EXIT_DATA_ERROR;
            } else {
                temp_exists = 0;
            }
        }
        if (status != EXIT_SUCCESS_CODE) {
            remove_temp();
        }
        free(out->target);
        out->target = NULL;
    }
    return status;
}

/* Whether the output `path` ('-': standard output) is, as it is now, the same file as the
 * open input fd: by device and inode, so that another name, a hard link or a symbolic link
 * is found too. A terminal or /dev/null may well be both, and a socket (inetd) is: those
 * are not overwritten by writing. */
static bool output_is_input(const char *path, int fd)
{
    struct stat output;
    struct stat input;
    bool exists = strcmp(path, "-") == 0 ? fstat(STDOUT_FILENO, &output) == 0
                                         : stat(path, &output) == 0;
    return exists && fd >= 0 && fstat(fd, &input) == 0 && output.st_dev == input.st_dev &&
           output.st_ino == input.st_ino && !S_ISCHR(output.st_mode) &&
           !S_ISSOCK(output.st_mode);
}

/* EXIT_SUCCESS_CODE, or the usage error reported: writing the output would destroy an
 * input before (or while) it is read. */
static int refuse_output_on_input(const char *output_option, const char *output_path,
                                  const char *input_option, const char *input_path, int fd)
{
    if (!output_is_input(output_path, fd)) {
        return EXIT_SUCCESS_CODE;
    }
    return usage_error("%s %s is the same file as %s %s: it would be overwritten",
                       output_option, path_text(output_path), input_option,
                       path_text(input_path));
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
static int start_application(const options_t *options, app_replay_t *app)
{
    app_settings_t settings;
    app_settings_error_t error;
    estimator_config_t config;
    char fault[SIM_CONFIG_FAULT_MAX];

    app_settings_default(&settings);
    settings.upper_arm_m = options->config.upper_arm_m;
    settings.forearm_m = options->config.forearm_m;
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
static int open_session(const options_t *options, const char *output_option,
                        const char *output_path, session_mode_t mode, session_reader_t *reader,
                        FILE **in)
{
    const char *input_name = strcmp(options->input, "-") == 0 ? "<stdin>" : options->input;
    int status;
    *in = strcmp(options->input, "-") == 0 ? stdin : fopen(options->input, "rb");
    if (*in == NULL) {
        fprintf(stderr, PROGRAM ": %s: %s\n", path_text(options->input), strerror(errno));
        return EXIT_DATA_ERROR;
    }
    /* Before anything is read: an output file given as the input would otherwise fail for
     * its columns and hide that the session is about to be overwritten. */
    status = refuse_output_on_input(output_option, output_path, "--input", options->input,
                                    fileno(*in));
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
    struct sigaction action;
    size_t i;

    memset(&action, 0, sizeof action);
    action.sa_handler = on_stop_signal;
    (void)sigemptyset(&action.sa_mask);
    for (i = 0; i < sizeof signals / sizeof signals[0]; i++) {
        (void)sigaction(signals[i], &action, NULL);
    }
}

/* The CAN side of a board mode: the socket, or the input log and the output. */
typedef struct {
    host_can_socket_t *socket;
    host_can_log_t *log;
    output_t out;
} board_bus_t;

/* EXIT_SUCCESS_CODE, or the usage error reported: --can-out is the robot's log, or one of
 * the storage's slot files (the session was compared before it was read). */
static int refuse_can_out_on_inputs(const options_t *options, const host_can_log_t *log)
{
    int status = refuse_output_on_input("--can-out", options->can_out, "--can-in",
                                        options->can_in, host_can_log_input_fd(log));
    for (uint32_t slot = 0; slot < HAL_STORAGE_SLOTS && status == EXIT_SUCCESS_CODE; slot++) {
        if (output_is_input(options->can_out, host_storage_fd(slot))) {
            status = usage_error("--can-out %s is the same file as --storage %s (its "
                                 "slot%u.bin): it would be overwritten",
                                 path_text(options->can_out), path_text(options->storage),
                                 (unsigned)slot);
        }
    }
    return status;
}

static int open_bus(const options_t *options, board_bus_t *bus)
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
    if (!output_open(&bus->out, options->can_out)) {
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
    status = output_close(&bus->out, status,
                          bus->log != NULL ? host_can_log_write_error(bus->log) : 0);
    host_can_log_close(bus->log);
    host_can_socket_close(bus->socket);
    return status;
}

static int run_board(const options_t *options)
{
    session_reader_t reader;
    char error[HOST_ERROR_MAX];
    board_bus_t bus = {NULL, NULL, {NULL, NULL, OUTPUT_STDOUT, NULL}};
    bool live = options->can_iface != NULL;
    int status = EXIT_SUCCESS_CODE;

    FILE *in = fopen(options->adc_replay, "rb");
    if (in == NULL) {
        fprintf(stderr, PROGRAM ": %s: %s\n", path_text(options->adc_replay),
                strerror(errno));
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
    print_help(stdout);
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
static int run_replay(const options_t *options)
{
    static estimator_t estimator; /* large; no need for it on the stack */
    static app_replay_t app;
    session_reader_t reader;
    posture_writer_t writer;
    estimator_error_t init_error;
    counts_t counts = {0, 0, 0, 0};
    FILE *in = NULL;
    output_t out = {NULL, NULL, OUTPUT_STDOUT, NULL};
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

    if (!output_open(&out, options->output)) {
        status = EXIT_DATA_ERROR;
    } else if (!posture_writer_open(&writer, out.file)) {
        fprintf(stderr, PROGRAM ": %s: %s\n", output_name(&out), strerror(writer.error_number));
        posture_writer_close(&writer);
        status = EXIT_DATA_ERROR;
    } else {
        char name[SIM_TEXT_PATH];
        (void)snprintf(name, sizeof name, "%s", output_name(&out));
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
                    counts.samples, counts.rejected, counts.gyro_only, counts.restarts,
                    elapsed, elapsed > 0.0 ? (double)counts.samples / elapsed : 0.0);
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
static int run_calibrate(const options_t *options)
{
    static calibration_t calibration; /* the windows: tens of kilobytes */
    calibration_result_t result;
    session_reader_t reader;
    session_row_t row;
    session_status_t read_status;
    output_t out = {NULL, NULL, OUTPUT_STDOUT, NULL};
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
    status = open_session(options, "--calibration-out", options->calibration_out,
                          SESSION_MODE_SI, &reader, &in);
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
                path_text(options->calibration_out));
        return EXIT_DATA_ERROR;
    }
    if (!output_open(&out, options->calibration_out)) {
        return EXIT_DATA_ERROR;
    }
    status = calibration_file_write(out.file, &result) ? EXIT_SUCCESS_CODE : EXIT_DATA_ERROR;
    return output_close(&out, status, status == EXIT_SUCCESS_CODE ? 0 : errno);
}

int main(int argc, char **argv)
{
    options_t options;
    int status = parse_options(argc, argv, &options);
    if (status == EXIT_SUCCESS_CODE) {
        if (options.help) {
            status = print_help_checked();
        } else if (options.adc_replay != NULL) {
            status = run_board(&options);
        } else if (options.calibrate) {
            status = run_calibrate(&options);
        } else {
            status = run_replay(&options);
        }
    }
    /* Whatever went to standard output was reported where it was written. Standard error
     * cannot report its own failure, but a summary or message that was not written must
     * not end in success either. */
    if (status == EXIT_SUCCESS_CODE && (fflush(stderr) != 0 || ferror(stderr))) {
        status = EXIT_DATA_ERROR;
    }
    return status;
}
