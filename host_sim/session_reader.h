/* Streaming reader of the session CSV (docs/host-simulator.md).
 *
 * Accepted layout:
 *   - an optional UTF-8 byte order mark, then '#' comment lines (blanks may precede the
 *     '#') and blank lines;
 *   - one header row naming the columns; columns are found by name, in any order, and
 *     every column that is not required is skipped without being converted. Names must be
 *     non-empty and unique, the ignored ones included (the rules of the Python reader,
 *     scripts/armpose/session.py): a malformed header means a broken writer;
 *   - one data row per sample with exactly as many fields as the header.
 * Fields may be surrounded by spaces or tabs. Lines may end in LF or CRLF. Quoted fields are
 * not supported (the session writers never quote). Blank lines are tolerated at the end of
 * the file only: a blank line followed by more data is an error, since it usually means two
 * files were concatenated or a writer was interrupted. A '#' line after the header is an
 * error too.
 *
 * Values: the required columns accept the numbers of replay/number_text.h (strtod's
 * text in the C locale: decimal, hex floats, inf, infinity, nan; at most 400 significant
 * digits), converted to the correctly rounded double, like the emulated target's reader.
 * Sensor columns may be nan or inf.
 * Non-finite sensor values are deliberately NOT a file error: they are what a broken sensor
 * channel looks like, and the estimator's job is to reject such a sample and flag it
 * (ESTIMATOR_FLAG_INPUT_REJECTED). A value beyond the float range becomes +-inf for the same
 * reason. The time column is different: it structures the file, so t must be finite and
 * strictly increasing.
 *
 * ADC mode (session_reader_open_mode, SESSION_MODE_ADC): the rows are the board's ADC frames.
 * The required columns are then t, wrist_*, hand_* and the 14 adc_* count sums (the
 * simulator's, scripts/armpose/simulate.py ADC_COLUMNS, in SENSOR_CHANNEL_* order: see
 * session_adc_column_name); the SI sensor columns are not required and, like any other
 * column, not read. A count must be written as decimal digits, of value 0 .. 2^32 - 1
 * ("1e3" or "2048.0" are numbers but not counts); t must also be 0 or more and below
 * 2^53 us, since it becomes the frame's time in whole microseconds
 * (replay/replay_frame.h):
 *   session.csv:9: column 'adc_gyro_x': not a count (0..4294967295, digits only): "-3"
 *   session.csv:2: column 't': ADC mode needs 0 <= t < 2^53 us, got -0.001
 * In the SI mode the adc_* columns are ignored columns, as before.
 *
 * A NUL byte anywhere is an error of its line, found before the line's length is: a text
 * file has none, and /dev/zero or a binary file ends at its first.
 *
 * Every error names the file and line, and the column when one field is at fault:
 *   session.csv:57: column 'gyro_y': not a number: "abc"
 * Once an error is reported the reader stays in the error state. */
#ifndef ARMPOSE_SESSION_READER_H
#define ARMPOSE_SESSION_READER_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "estimator.h"

/* Longest accepted line, without its line ending. A row of the simulator's ~60 columns is
 * about 1.5 kB; anything near this limit is not a session file. */
#define SESSION_MAX_LINE 65536u
/* Most header fields accepted; it bounds the one-off duplicate check (quadratic). */
#define SESSION_MAX_COLUMNS 1024u

typedef enum {
    SESSION_OK = 0,
    SESSION_END,                  /* no more rows; not an error */
    SESSION_ERROR                 /* see session_reader_error() */
} session_status_t;

/* The columns of the SI mode, in the order of session_column_name(). */
typedef enum {
    SESSION_COL_T = 0,
    SESSION_COL_GYRO_X,
    SESSION_COL_GYRO_Y,
    SESSION_COL_GYRO_Z,
    SESSION_COL_ACC_A_X,
    SESSION_COL_ACC_A_Y,
    SESSION_COL_ACC_A_Z,
    SESSION_COL_ACC_B_X,
    SESSION_COL_ACC_B_Y,
    SESSION_COL_ACC_B_Z,
    SESSION_COL_WRIST_X,
    SESSION_COL_WRIST_Y,
    SESSION_COL_WRIST_Z,
    SESSION_COL_HAND_Q0,
    SESSION_COL_HAND_Q1,
    SESSION_COL_HAND_Q2,
    SESSION_COL_HAND_Q3,
    SESSION_COL_COUNT
} session_column_t;

/* The raw ADC columns of the ADC mode, in SENSOR_CHANNEL_* order. */
#define SESSION_ADC_COLUMNS 14u
/* Every column a reader can look for: the SI mode's, then the ADC count sums. */
#define SESSION_SLOT_COUNT (SESSION_COL_COUNT + SESSION_ADC_COLUMNS)

typedef enum {
    SESSION_MODE_SI = 0,          /* the estimator's SI inputs (docs/host-simulator.md) */
    SESSION_MODE_ADC              /* t, the robot pose and the raw ADC count sums */
} session_mode_t;

typedef struct {
    double t;                     /* s, finite, strictly increasing */
    /* Every sensor field filled; dt_s and sensor_flags are left 0 for the caller, which
     * knows the previous sample's time. ADC mode: only wrist_m and hand, the rest 0. */
    estimator_sample_t sample;
    /* ADC mode only (0 otherwise): t in whole microseconds, the count sums. */
    uint64_t time_us;
    uint32_t adc[SESSION_ADC_COLUMNS];
} session_row_t;

typedef struct {
    unsigned long line;           /* 1-based; 0 when the error is not about a line */
    long column;                  /* 1-based field number; 0 when not about one field */
    char message[512];            /* complete: "NAME:LINE: column 'x': ..." */
} session_error_t;

typedef struct {
    FILE *file;                   /* not owned */
    char name[256];
    char *buffer;                 /* window on the file: [start, end) is unread */
    size_t capacity;
    size_t start;
    size_t end;
    bool eof;
    bool nul_read;                /* some byte read so far was a NUL */
    bool stream;                  /* a pipe or FIFO: its last line needs its newline */
    bool failed;
    unsigned long line;           /* lines consumed so far */
    unsigned long pending_blank_line; /* first blank line after the header, if any */
    size_t field_count;           /* of the header */
    session_mode_t mode;
    uint8_t *field_slot;          /* per header field: its slot (below), or SLOT_NONE */
    /* 1-based field number of each column looked for, 0 if absent or not looked for. Slots
     * are session_column_t, then SESSION_COL_COUNT + the ADC column's channel. */
    long slot_field[SESSION_SLOT_COUNT];
    size_t last_required_field;   /* 0-based; the fields after it are only counted */
    bool have_previous_t;
    double previous_t;
    session_error_t error;
} session_reader_t;

/* Reads comments and the header. `name` is used in messages (copied escaped, as
 * sim_text.h does it, and cut to fit).
 * On SESSION_ERROR the error is set; session_reader_close must be called in every case. */
session_status_t session_reader_open(session_reader_t *reader, FILE *file, const char *name);
/* The same, in the given mode (session_reader_open is SESSION_MODE_SI). */
session_status_t session_reader_open_mode(session_reader_t *reader, FILE *file,
                                          const char *name, session_mode_t mode);
/* SESSION_OK with *row filled, SESSION_END after the last row, or SESSION_ERROR. */
session_status_t session_reader_next(session_reader_t *reader, session_row_t *row);
const session_error_t *session_reader_error(const session_reader_t *reader);
/* Frees the buffers; does not close the FILE. Safe on a zeroed or failed reader. */
void session_reader_close(session_reader_t *reader);

const char *session_column_name(session_column_t column);
/* "adc_acc_a_x" ... "adc_gyro_ref_z" for channel 0 .. SESSION_ADC_COLUMNS - 1, else "?". */
const char *session_adc_column_name(unsigned channel);

#endif
