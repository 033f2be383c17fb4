/* The host simulator's platform: the HAL interfaces (hal/hal_*.h) for armpose-sim's board
 * modes (--adc-replay), and what the simulator needs to set them up and read them out.
 *
 *   host_clock.c     hal_time.h      virtual time: the time of the last released ADC frame
 *   host_sampling.c  hal_sampling.h  ADC frames from a session file's adc_* columns, released
 *                                    by the pacing rule below
 *   host_can.c       hal_can.h       one of two backends, chosen at run time:
 *   host_can_log.c                     candump -L log files (input read, output written)
 *   host_can_socket.c                  a SocketCAN raw socket on an interface
 *   host_storage.c   hal_storage.h   two slot files in a directory, or RAM
 *   host_watchdog.c  hal_watchdog.h  virtual: counts and reports missed kicks, never resets
 *   host_board.c     hal_board.h     idle waits for the live socket or the next frame due
 *   host_app.c       the board's main loop over all of these, and its summary
 *
 * Virtual time. Row i of the session (from 0) is ADC frame i+1 at t_i, the row's t in
 * whole microseconds (replay_frame.h). hal_time_us() is the time of the last released frame,
 * t_0 before the first: a hand pose received before frame i is stamped t_{i-1}. Sent frames
 * carry the time they are transmitted at, the end of the loop's pass: a response to a
 * request received before frame i goes out in the pass that takes frame i, at t_i.
 *
 * Pacing, i.e. when frame i is released:
 *   log mode   once every input frame whose aligned log time is <= t_i has been delivered.
 *              Alignment: a log frame at log time T is at T - T_pose + t_0, where T_pose is
 *              the log time of the first hand pose frame (0x100 or 0x101) in the log, or of
 *              its first frame if it has none: the robot's first pose meets the first row.
 *   live mode  once a complete hand pose has been received since frame i-1 was released
 *              (the application's poses_received moved); receiving stops meanwhile, so
 *              frames queued behind that pose wait for the next frame. With no complete
 *              pose for pace_timeout_ms of real time (start_timeout_ms before the first one),
 *              frames are released at 1 kHz real time until poses come again, so a silent
 *              robot gives a pose fault, not a stall.
 * With one complete pose per row at the row's time, and other frames (configuration
 * requests) strictly between rows, both rules release every frame after the same inputs:
 * the two modes give the same frames.
 *
 * Not thread-safe, no reentrancy: one simulated board per process. */
#ifndef ARMPOSE_HOST_HAL_H
#define ARMPOSE_HOST_HAL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <signal.h>
#include <stdio.h>

#include "app_loop.h"
#include "hal_can.h"
#include "hal_status.h"
#include "session_reader.h"
#include "sim_config.h"

#define HOST_ERROR_MAX 600u

/* ---------------------------------------------------------------------------------------
 * Clock (host_clock.c) */

/* Sets the virtual time; the clock never goes backwards (a smaller value is ignored). */
void host_clock_set(uint64_t now_us);
/* Real monotonic time, for the live pacing only. */
uint64_t host_real_us(void);

/* ---------------------------------------------------------------------------------------
 * Sampling and pacing (host_sampling.c) */

typedef enum {
    HOST_PACE_LOG = 0,
    HOST_PACE_LIVE
} host_pace_mode_t;

typedef struct {
    host_pace_mode_t mode;
    uint32_t pace_timeout_ms;  /* live: without a pose this long, release at 1 kHz */
    uint32_t start_timeout_ms; /* live: the same before the first pose */
} host_pacing_t;

typedef struct {
    uint32_t released;   /* frames released */
    uint32_t on_pose;    /* live: released because a pose arrived */
    uint32_t on_timeout; /* live: released by the silence rule */
} host_pacing_counts_t;

/* Takes the open reader (ADC mode; not owned) and reads its first row, whose time starts
 * the virtual clock. False with *error filled (the reader's message) on a data error. */
bool host_sampling_open(session_reader_t *reader, const host_pacing_t *pacing,
                        char error[HOST_ERROR_MAX]);
/* The application's poses_received counter, which the live pacing watches. */
void host_sampling_watch_poses(const uint32_t *poses_received);
/* t_0 (0 for a session without rows). */
uint64_t host_sampling_first_time_us(void);
/* Every row released and taken. */
bool host_sampling_finished(void);
/* A data error in a later row: true and the message. */
bool host_sampling_failed(const char **message);
/* Log mode: input frames at or before this aligned time may be delivered now (the next
 * frame's time); INT64_MIN once the last frame was released. */
int64_t host_sampling_horizon_us(void);
/* Live mode: whether received frames may be handed to the application now. */
bool host_sampling_rx_open(void);
/* Live mode: microseconds of real time until a release may become due without input
 * (0: due now); UINT64_MAX when only input can make one due. */
uint64_t host_sampling_wait_us(void);
host_pacing_counts_t host_sampling_counts(void);

/* ---------------------------------------------------------------------------------------
 * CAN (host_can.c): the backend table and the parts both backends share */

typedef struct {
    uint32_t received; /* frames handed to the application */
    uint32_t filtered; /* frames the acceptance filters kept out (log mode: also
                                   * extended, remote and CAN FD frames) */
    uint32_t error_frames;
    uint32_t transmitted;
    uint32_t tx_errors; /* transmits refused for another reason than a full queue */
} host_can_counts_t;

typedef struct {
    hal_status_t (*start)(void *context, const hal_can_filter_t *filters, uint32_t count);
    hal_status_t (*transmit)(void *context, const hal_can_frame_t *frame);
    bool (*receive)(void *context, hal_can_frame_t *frame);
    /* Log mode: whether an input frame at or before until_us has not been delivered yet
     * (NULL: live). */
    bool (*input_waiting)(void *context, int64_t until_us);
    /* Live mode: block until input, room to transmit (when want_tx) or timeout_us
     * (NULL: never blocks). */
    void (*wait)(void *context, uint64_t timeout_us, bool want_tx);
} host_can_backend_t;

void host_can_select(const host_can_backend_t *backend, void *context);
bool host_can_input_waiting(int64_t until_us);
void host_can_wait(uint64_t timeout_us, bool want_tx);
/* The last transmit was refused for lack of room. */
bool host_can_tx_blocked(void);
host_can_counts_t *host_can_counts(void);
/* The bus status every backend fills in (hal_can_get_status returns a copy). */
hal_can_status_t *host_can_status(void);
/* Whether a frame passes the filters given to hal_can_start. */
bool host_can_accepts(uint32_t id);
/* Bus state changes from error frames go to stderr unless quiet; `name` is the interface,
 * as read or given (it is printed escaped). */
void host_can_set_reporting(const char *name, bool quiet);
/* A SocketCAN error frame (can_id without CAN_ERR_FLAG, its 8 data bytes) into the status:
 * bus-off, restarted, controller error-passive / active, receive overflow, error counters.
 * Counted in error_frames. */
void host_can_error_frame(uint32_t error_class, const uint8_t data[8]);

/* ---------------------------------------------------------------------------------------
 * candump -L log files (host_can_log.c) */

#define HOST_CAN_IFACE_MAX 16u /* IFNAMSIZ, terminator included */
/* An interface name escaped for printing (sim_text.h): 4 characters a byte at most. */
#define HOST_CAN_IFACE_TEXT_MAX (4u * (HOST_CAN_IFACE_MAX - 1u) + 1u)

typedef struct host_can_log host_can_log_t;

/* Opens the input log, read ahead to its first hand pose frame for the alignment (the
 * lines up to it are checked) and rewound: it must be a file. NULL with *error filled.
 * A NUL byte in a line is an error of that line, "FILE:LINE: NUL byte ...". */
host_can_log_t *host_can_log_open(const char *input_path, uint64_t first_time_us,
                                  char error[HOST_ERROR_MAX]);
/* Where transmitted frames go (not owned, not closed). */
void host_can_log_set_output(host_can_log_t *log, FILE *out);
void host_can_log_close(host_can_log_t *log);
extern const host_can_backend_t host_can_log_backend;
/* A malformed or unreadable input line: true and the message "FILE:LINE: ...". Output
 * write errors stay in the output stream's error flag. */
bool host_can_log_failed(const host_can_log_t *log, const char **message);
/* The interface name the output is written with: the input's first one, else vcan0, as
 * read (the output has it escaped, sim_text.h). */
const char *host_can_log_interface(const host_can_log_t *log);
/* The input's descriptor, to tell whether an output is the same file. */
int host_can_log_input_fd(const host_can_log_t *log);
/* errno of the first failed write to the output, 0 if none failed. */
int host_can_log_write_error(const host_can_log_t *log);

/* One line of a candump -L log: "(SEC.USEC) IFACE ID#DATA". Exposed for the output side
 * and for tests; formats into `line` (at least HOST_CAN_LOG_LINE_MAX bytes) without
 * newline and returns its length. iface is printed as given, up to
 * HOST_CAN_IFACE_TEXT_MAX - 1 characters: the caller escapes it. */
#define HOST_CAN_LOG_LINE_MAX 128u
size_t host_can_log_format(char *line, uint64_t time_us, const char *iface,
                           const hal_can_frame_t *frame);

/* ---------------------------------------------------------------------------------------
 * SocketCAN (host_can_socket.c) */

typedef enum {
    HOST_SOCKET_OK = 0,
    HOST_SOCKET_NO_AF_CAN,    /* the kernel has no SocketCAN (or no CAN_RAW) */
    HOST_SOCKET_NO_INTERFACE, /* no interface of that name */
    HOST_SOCKET_NOT_CAN,      /* an interface, but not a CAN one */
    HOST_SOCKET_DOWN,         /* the interface is not up */
    HOST_SOCKET_ERROR         /* anything else; the message says what */
} host_socket_result_t;

typedef struct host_can_socket host_can_socket_t;

/* Creates a raw CAN socket bound to iface, non-blocking. NULL with *result and *error. */
host_can_socket_t *host_can_socket_open(const char *iface, host_socket_result_t *result,
                                        char error[HOST_ERROR_MAX]);
void host_can_socket_close(host_can_socket_t *socket);
extern const host_can_backend_t host_can_socket_backend;

/* ---------------------------------------------------------------------------------------
 * Storage (host_storage.c) */

#define HOST_STORAGE_SLOT_SIZE 0x4000u /* the board's configuration sectors: 16 KiB */

/* directory NULL: RAM only, erased at start. Otherwise two files DIR/slot0.bin and
 * DIR/slot1.bin, created erased (0xff) when absent; the directory is created when absent
 * (one level). False with *error filled. */
bool host_storage_open(const char *directory, char error[HOST_ERROR_MAX]);
void host_storage_close(void);
/* A slot file's descriptor, to tell whether an output is the same file; -1 in RAM. */
int host_storage_fd(uint32_t slot);

/* ---------------------------------------------------------------------------------------
 * Watchdog (host_watchdog.c) */

/* Called when virtual time advances: a lapse beyond the timeout since the last kick is
 * reported on stderr and counted (once per lapse). */
void host_watchdog_check(uint64_t now_us);
uint32_t host_watchdog_timeouts(void);

/* ---------------------------------------------------------------------------------------
 * Board (host_board.c) */

/* quiet: no fault LED messages. live: hal_board_idle blocks on the CAN backend. */
void host_board_configure(bool quiet, bool live);
bool host_board_fault_led(void);

/* ---------------------------------------------------------------------------------------
 * The board's main loop (host_app.c) */

/* Settings given on the command line, laid over those the board booted with (storage or
 * defaults) as if it had booted with them: nothing is saved. */
typedef struct {
    bool upper_arm_given;
    bool forearm_given;
    bool accel_a_given; /* --accel-a, --accel-a-pos or --calibration */
    bool accel_b_given;
    bool shoulder_given;
    bool mount_given;
    bool handle_offset_given;
    float upper_arm_m;
    float forearm_m;
    vec3_t accel_a_m; /* positions, as the settings hold them */
    vec3_t accel_b_m;
    vec3_t shoulder_m;
    quat_t mount;
    quat_t handle_offset;
    sim_options_given_t options; /* which options (or file) set them, for the messages */
} host_geometry_t;

typedef struct {
    bool live;
    bool quiet;
    const char *interface; /* live: for the ready line */
    host_geometry_t geometry;
    const volatile sig_atomic_t *stop; /* set by a signal handler: stop cleanly */
    const host_can_log_t *log;         /* log mode: its input errors end the run */
} host_app_config_t;

/* app_loop_boot, then app_loop_poll (and hal_board_idle when nothing is left to do, as
 * app_loop_run does) until every row is processed and the transmit queue is empty, or
 * *stop. Prints the ready line (live) and the summary (unless quiet) on stderr. Returns the
 * exit status: 0, 1 on a data error (message printed), 2 for settings the application
 * refuses. */
int host_app_run(const host_app_config_t *config);

#endif
