/* armpose-sim's command line (sim_options.h): the help text and the parser. */
#include "sim_options.h"

#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#include "armpose/calibration.h"
#include "calibration_file.h"
#include "sim_text.h"

#define PROGRAM "armpose-sim"

#define DEFAULT_PACE_TIMEOUT_MS 50u
#define DEFAULT_START_TIMEOUT_MS 10000u
#define MAX_TIMEOUT_MS 3600000u

void sim_options_print_help(FILE *out)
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
          "  "
          "t,qs0,qs1,qs2,qs3,qe0,qe1,qe2,qe3,qw0,qw1,qw2,qw3,theta1,...,theta7,\n"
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

/* The message into *error; false, for the caller to return. */
#if defined(__GNUC__)
__attribute__((format(printf, 3, 4)))
#endif
static bool
fail(sim_options_error_t *error, bool usage, const char *format, ...)
{
    va_list args;
    error->usage = usage;
    va_start(args, format);
    (void)vsnprintf(error->message, sizeof error->message, format, args);
    va_end(args);
    return false;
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

/* The combinations of the board modes. */
static bool check_board_options(const sim_options_t *options, const bool seen[OPT_COUNT],
                                sim_options_error_t *error)
{
    static const option_id_t other_modes[] = {OPT_INPUT, OPT_OUTPUT, OPT_ADC};
    static const option_id_t not_in_app[] = {OPT_SENSOR_FILTER, OPT_NO_GATE};
    size_t i;
    for (i = 0; i < sizeof other_modes / sizeof other_modes[0]; i++) {
        if (seen[other_modes[i]]) {
            return fail(error, true,
                        "%s cannot be used with --adc-replay: the board modes "
                        "read the session given to --adc-replay and send CAN frames, no "
                        "posture CSV",
                        option_table[other_modes[i]].name);
        }
    }
    for (i = 0; i < sizeof not_in_app / sizeof not_in_app[0]; i++) {
        if (seen[not_in_app[i]]) {
            return fail(error, true,
                        "%s cannot be used with --adc-replay: the application always "
                        "runs the estimator's own filter inversion and gate",
                        option_table[not_in_app[i]].name);
        }
    }
    bool live = seen[OPT_CAN];
    bool log = seen[OPT_CAN_IN] || seen[OPT_CAN_OUT];
    if (live && log) {
        return fail(error, true,
                    "--can (live bus) and --can-in/--can-out (log files) exclude each "
                    "other");
    }
    if (!live && !log) {
        return fail(error, true,
                    "--adc-replay needs a bus: --can-in LOG --can-out LOG, or --can "
                    "IFACE");
    }
    if (log && options->can_in == NULL) {
        return fail(error, true,
                    "--can-out needs --can-in: the log of the frames the board "
                    "receives");
    }
    if (log && options->can_out == NULL) {
        return fail(error, true, "--can-in needs --can-out: where the frames the board sends go");
    }
    if (log && strcmp(options->can_in, "-") == 0) {
        return fail(error, true, "--can-in: a file, not standard input (the log is read twice)");
    }
    if (!live && (seen[OPT_PACE_TIMEOUT] || seen[OPT_START_TIMEOUT])) {
        return fail(
            error, true, "%s applies to the live mode (--can) only",
            option_table[seen[OPT_PACE_TIMEOUT] ? OPT_PACE_TIMEOUT : OPT_START_TIMEOUT].name);
    }
    return true;
}

/* --calibration FILE.json: its parameters for every member no option gave. A file that
 * cannot be read or parsed is a data error; values the estimator refuses are a
 * configuration error naming the file, not an option. */
static bool apply_calibration_file(sim_options_t *options, const bool seen[OPT_COUNT],
                                   sim_options_error_t *error)
{
    calibration_parameters_t p;
    estimator_config_t alone;
    estimator_config_fault_t fault;
    char message[CALIBRATION_FILE_ERROR_MAX];
    FILE *in = fopen(options->calibration_in, "rb");
    bool read;
    if (in == NULL) {
        return fail(error, false, "%s: %s", sim_text_path(options->calibration_in),
                    strerror(errno));
    }
    read = calibration_file_read(in, &p, message);
    (void)fclose(in);
    if (!read) {
        return fail(error, false, "%s: %s", sim_text_path(options->calibration_in), message);
    }
    estimator_config_default(&alone);
    calibration_apply(&p, &alone);
    if (estimator_validate(&alone, &fault) != ESTIMATOR_OK) {
        return fail(error, true, "%s: %s %s", sim_text_path(options->calibration_in),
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
    return true;
}

/* The board modes lay what the command line and the calibration file set over the settings
 * the board booted with; every other member keeps the board's value. */
static void fill_geometry(sim_options_t *options, const bool seen[OPT_COUNT])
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

bool sim_options_parse(int argc, char **argv, sim_options_t *options, sim_options_error_t *error)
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
            return fail(error, true, "unexpected argument '%s' (options start with --)",
                        sim_text_item(arg));
        }
        name_length = strcspn(arg, "=");
        for (id = 0; id < OPT_COUNT; id++) {
            if (strlen(option_table[id].name) == name_length &&
                strncmp(option_table[id].name, arg, name_length) == 0) {
                break;
            }
        }
        if (id == OPT_COUNT) {
            char name[SIM_TEXT_SHORT];
            return fail(error, true, "unknown option '%s'",
                        sim_text_escape(name, sizeof name, arg, name_length));
        }
        if (seen[id]) {
            return fail(error, true, "%s given more than once", option_table[id].name);
        }
        seen[id] = true;
        if (option_table[id].takes_value) {
            if (arg[name_length] == '=') {
                value = arg + name_length + 1;
            } else if (i + 1 < argc) {
                value = argv[++i];
            } else {
                return fail(error, true, "%s needs a value (%s)", option_table[id].name,
                            option_table[id].value_name);
            }
        } else if (arg[name_length] == '=') {
            return fail(error, true, "%s takes no value", option_table[id].name);
        }

        switch ((option_id_t)id) {
            case OPT_INPUT:
            case OPT_OUTPUT:
                if (value[0] == '\0') {
                    return fail(error, true, "%s: empty path", option_table[id].name);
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
                    return fail(error, true, "%s: not a finite number: '%s'", option_table[id].name,
                                sim_text_item(value));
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
                    return fail(error, true, "%s: expected three finite numbers X,Y,Z, got '%s'",
                                option_table[id].name, sim_text_item(value));
                }
                *(id == OPT_ACCEL_A_POS   ? &options->config.accel_a_m
                  : id == OPT_ACCEL_B_POS ? &options->config.accel_b_m
                                          : &options->config.shoulder_m) =
                    (vec3_t){numbers[0], numbers[1], numbers[2]};
                break;
            case OPT_MOUNT:
                if (!parse_floats(value, numbers, 4)) {
                    return fail(error, true,
                                "%s: expected four finite numbers Q0,Q1,Q2,Q3, got '%s'",
                                option_table[id].name, sim_text_item(value));
                }
                options->config.mount = (quat_t){numbers[0], numbers[1], numbers[2], numbers[3]};
                break;
            case OPT_SENSOR_FILTER:
                if (!parse_floats(value, numbers, 2)) {
                    return fail(error, true, "%s: expected two finite numbers ACC,GYRO, got '%s'",
                                option_table[id].name, sim_text_item(value));
                }
                options->config.accel_filter_hz = numbers[0];
                options->config.gyro_filter_hz = numbers[1];
                break;
            case OPT_HANDLE_OFFSET:
                if (!parse_floats(value, numbers, 4)) {
                    return fail(error, true,
                                "%s: expected four finite numbers Q0,Q1,Q2,Q3, got '%s'",
                                option_table[id].name, sim_text_item(value));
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
                    return fail(error, true, "%s: empty path", option_table[id].name);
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
                    return fail(error, true,
                                "--can: an interface name has 1 to %u characters, got '%s'",
                                HOST_CAN_IFACE_MAX - 1u, sim_text_item(value));
                }
                options->can_iface = value;
                break;
            case OPT_PACE_TIMEOUT:
            case OPT_START_TIMEOUT: {
                uint32_t *ms =
                    id == OPT_PACE_TIMEOUT ? &options->pace_timeout_ms : &options->start_timeout_ms;
                if (!parse_milliseconds(value, ms)) {
                    return fail(error, true, "%s: expected whole milliseconds 1..%u, got '%s'",
                                option_table[id].name, MAX_TIMEOUT_MS, sim_text_item(value));
                }
                break;
            }
            case OPT_CALIBRATE:
                options->calibrate = true;
                break;
            case OPT_CALIBRATION_OUT:
            case OPT_CALIBRATION:
                if (value[0] == '\0') {
                    return fail(error, true, "%s: empty path", option_table[id].name);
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
        return true;
    }
    if ((seen[OPT_ACCEL_A] && seen[OPT_ACCEL_A_POS]) ||
        (seen[OPT_ACCEL_B] && seen[OPT_ACCEL_B_POS])) {
        bool a_clash = seen[OPT_ACCEL_A] && seen[OPT_ACCEL_A_POS];
        return fail(error, true,
                    "%s and %s exclude each other: a distance down the axis, or a "
                    "position",
                    a_clash ? "--accel-a" : "--accel-b",
                    a_clash ? "--accel-a-pos" : "--accel-b-pos");
    }
    if (options->calibration_in != NULL && !apply_calibration_file(options, seen, error)) {
        return false;
    }
    fill_geometry(options, seen);
    if (options->adc_replay != NULL) {
        if (seen[OPT_CALIBRATE] || seen[OPT_CALIBRATION_OUT]) {
            return fail(
                error, true, "%s cannot be used with --adc-replay",
                option_table[seen[OPT_CALIBRATE] ? OPT_CALIBRATE : OPT_CALIBRATION_OUT].name);
        }
        return check_board_options(options, seen, error);
    }
    static const option_id_t board_only[] = {OPT_CAN_IN,  OPT_CAN_OUT,      OPT_CAN,
                                             OPT_STORAGE, OPT_PACE_TIMEOUT, OPT_START_TIMEOUT};
    for (i = 0; i < (int)(sizeof board_only / sizeof board_only[0]); i++) {
        if (seen[board_only[i]]) {
            return fail(error, true, "%s needs --adc-replay SESSION.csv (the board modes)",
                        option_table[board_only[i]].name);
        }
    }
    if (options->adc) {
        /* The application's settings have no field for these: silently ignoring one would
         * replay something other than what was asked for. */
        static const option_id_t not_with_adc[] = {OPT_SENSOR_FILTER, OPT_NO_GATE};
        for (i = 0; i < (int)(sizeof not_with_adc / sizeof not_with_adc[0]); i++) {
            if (seen[not_with_adc[i]]) {
                return fail(error, true,
                            "%s cannot be used with --adc: the application "
                            "always runs the estimator's own filter inversion and gate",
                            option_table[not_with_adc[i]].name);
            }
        }
    }
    if (options->calibrate || seen[OPT_CALIBRATION_OUT]) {
        if (!options->calibrate) {
            return fail(error, true, "--calibration-out needs --calibrate");
        }
        if (options->adc || seen[OPT_OUTPUT]) {
            return fail(error, true,
                        "--calibrate writes a calibration, not postures: %s cannot be "
                        "used with it",
                        options->adc ? "--adc" : "--output");
        }
        if (options->input == NULL || options->calibration_out == NULL) {
            return fail(error, true,
                        "--calibrate needs --input SESSION.csv and --calibration-out "
                        "FILE.json");
        }
        return true;
    }
    if (options->input == NULL) {
        return fail(error, true, "--input is required");
    }
    if (options->output == NULL) {
        return fail(error, true, "--output is required");
    }
    return true;
}
