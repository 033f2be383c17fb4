/* Session CSV reader for the emulated target (docs/host-simulator.md): no allocation, no
 * stdio, one small chunk buffer; the bytes come from a read callback (semihosting on the
 * target, so the parser itself is plain portable C).
 *
 * Layout, as the host reader (host_sim/session_reader.h) accepts it: an optional UTF-8 byte
 * order mark, '#' comment lines and blank lines, one header row naming the columns (found by
 * name, any order, names non-empty), then one row per sample with exactly as many fields as
 * the header. Fields may be surrounded by spaces or tabs; lines end in LF or CRLF; a blank
 * line is tolerated at the end of the file only; a '#' line after the header is an error.
 * t must be finite and strictly increasing; the sensor values may be nan or inf (the
 * estimator rejects such a sample, which is what a broken channel looks like).
 *
 * Differences from the host reader, none of which a session writer triggers:
 *   - a field longer than EMU_SESSION_FIELD_MAX - 1 characters in a column this reader
 *     converts is an error (the host accepts any length up to its 64 KiB line);
 *   - duplicate names are detected among the columns this reader looks for, not among the
 *     ignored ones;
 *   - a non-increasing t is quoted as written, where the host prints the shortest %g that
 *     reads back as the same double (the same text for anything a writer produces).
 * Numbers are not a difference: both readers convert them with replay/number_text (the
 * same grammar, the correctly rounded double), so the same text gives the same double.
 *
 * ADC mode (EMU_SESSION_MODE_ADC, the replay's --adc), as the host reader's
 * SESSION_MODE_ADC: t, wrist_*, hand_* and the 14 adc_* columns are required, the SI sensor
 * columns are not looked for; every count must be decimal digits, 0 .. 2^32 - 1, and t must
 * convert to a frame time (0 <= t < 2^53 us, replay/replay_frame.h), which the row then
 * carries with the counts.
 *
 * Every error is one message "NAME:LINE: ..." with the 1-based line number, worded as the
 * host's (tests/python/test_target.py compares them word for word). */
#ifndef ARMPOSE_EMU_SESSION_H
#define ARMPOSE_EMU_SESSION_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define EMU_SESSION_CHUNK 512u
#define EMU_SESSION_FIELD_MAX 64u
#define EMU_SESSION_MESSAGE_MAX 512u  /* as the host's: room for every ADC column in a message */

/* The columns the reader looks for: the 17 estimator inputs, then the 14 raw ADC count sums
 * of the front end. SI mode: the first required, the sums optional. ADC mode: see above. */
typedef enum {
    EMU_COL_T = 0,
    EMU_COL_GYRO_X, EMU_COL_GYRO_Y, EMU_COL_GYRO_Z,
    EMU_COL_ACC_A_X, EMU_COL_ACC_A_Y, EMU_COL_ACC_A_Z,
    EMU_COL_ACC_B_X, EMU_COL_ACC_B_Y, EMU_COL_ACC_B_Z,
    EMU_COL_WRIST_X, EMU_COL_WRIST_Y, EMU_COL_WRIST_Z,
    EMU_COL_HAND_Q0, EMU_COL_HAND_Q1, EMU_COL_HAND_Q2, EMU_COL_HAND_Q3,
    EMU_COL_REQUIRED_COUNT,
    EMU_COL_ADC_FIRST = EMU_COL_REQUIRED_COUNT, /* adc_acc_a_x ... adc_gyro_ref_z */
    EMU_COL_COUNT = EMU_COL_ADC_FIRST + 14
} emu_column_t;

#define EMU_ADC_COLUMNS 14u

typedef enum {
    EMU_SESSION_MODE_SI = 0,
    EMU_SESSION_MODE_ADC
} emu_session_mode_t;

typedef enum {
    EMU_SESSION_OK = 0,
    EMU_SESSION_END,
    EMU_SESSION_ERROR
} emu_session_status_t;

/* Bytes read into buffer (0 at the end of the input), or negative on a read error. */
typedef int32_t (*emu_read_fn)(void *context, char *buffer, uint32_t size);

typedef struct {
    emu_read_fn read;
    void *context;
    const char *name;             /* for messages; not copied */
    emu_session_mode_t mode;
    char chunk[EMU_SESSION_CHUNK];
    uint32_t position;
    uint32_t length;
    bool at_end;
    bool read_failed;
    bool failed;
    uint32_t line;                /* of the character being read, 1-based */
    uint32_t field_count;         /* of the header */
    uint32_t column_field[EMU_COL_COUNT]; /* 0-based header field of each column */
    bool column_present[EMU_COL_COUNT];
    uint8_t order[EMU_COL_COUNT]; /* present columns by field number */
    uint8_t present_count;
    uint32_t blank_line;          /* first blank line after the header, 0 if none */
    bool have_previous_t;
    double previous_t;
    char previous_t_text[EMU_SESSION_FIELD_MAX];
    uint32_t error_line;
    char message[EMU_SESSION_MESSAGE_MAX];
} emu_session_t;

typedef struct {
    double value[EMU_COL_COUNT];  /* the present columns; others 0 */
    /* ADC mode only (0 otherwise): t in whole microseconds, the count sums. */
    uint64_t time_us;
    uint32_t adc[EMU_ADC_COLUMNS];
} emu_row_t;

/* Reads comments and the header. `name` is used in messages. */
emu_session_status_t emu_session_open(emu_session_t *session, const char *name,
                                      emu_session_mode_t mode, emu_read_fn read,
                                      void *context);
emu_session_status_t emu_session_next(emu_session_t *session, emu_row_t *row);
bool emu_session_has(const emu_session_t *session, emu_column_t column);
const char *emu_session_column_name(emu_column_t column);

#endif
