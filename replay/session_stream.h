/* Streaming reader of the session CSV (docs/host-simulator.md), the one both builds use: the
 * host simulator through host_sim/session_reader.h (a FILE* adapter), the emulated targets
 * over semihosting (emu/). Portable C99 without allocation, stdio or static state: the bytes
 * come from the caller's read callback (session_source_t, after nanopb's pb_istream_t) into
 * the caller's buffer.
 *
 * Accepted layout:
 *   - an optional UTF-8 byte order mark, then '#' comment lines (blanks may precede the
 *     '#') and blank lines;
 *   - one header row naming the columns; columns are found by name, in any order, and
 *     every column that is not required is skipped without being converted. Names must be
 *     non-empty, not quoted and unique, the ignored ones included (the rules of the Python
 *     reader, scripts/armpose/session.py): a malformed header means a broken writer. At most
 *     SESSION_MAX_COLUMNS of them;
 *   - one data row per sample with exactly as many fields as the header.
 * Fields may be surrounded by spaces or tabs. Lines may end in LF or CRLF (a lone CR is
 * content) and hold at most SESSION_MAX_LINE bytes. Quoted fields are not supported (the
 * session writers never quote). Blank lines are tolerated at the end of the file only: a
 * blank line followed by more data is an error, since it usually means two files were
 * concatenated or a writer was interrupted. A '#' line after the header is an error too.
 *
 * Values: the required columns accept the numbers of replay/number_text.h (strtod's text in
 * the C locale: decimal, hex floats, inf, infinity, nan; at most 400 significant digits),
 * converted to the correctly rounded double. Sensor columns may be nan or inf.
 * Non-finite sensor values are deliberately NOT a file error: they are what a broken sensor
 * channel looks like, and the estimator's job is to reject such a sample and flag it
 * (ESTIMATOR_FLAG_INPUT_REJECTED). The time column is different: it structures the file, so
 * t must be finite and strictly increasing.
 *
 * ADC mode (SESSION_MODE_ADC): the rows are the board's ADC frames. The required columns are
 * then t, wrist_*, hand_* and the 14 adc_* count sums (the simulator's,
 * scripts/armpose/simulate.py ADC_COLUMNS, in SENSOR_CHANNEL_* order: see
 * session_adc_column_name); the SI sensor columns are not required and, like any other
 * column, not read. A count must be written as decimal digits, of value 0 .. 2^32 - 1
 * ("1e3" or "2048.0" are numbers but not counts); t must also be 0 or more and below
 * 2^53 us, since it becomes the frame's time in whole microseconds
 * (replay/replay_frame.h):
 *   session.csv:9: column 'adc_gyro_x': not a count (0..4294967295, digits only): "-3"
 *   session.csv:2: column 't': ADC mode needs 0 <= t < 2^53 us, got -0.001
 * In the SI mode the adc_* columns are ignored columns.
 *
 * A NUL byte anywhere is an error of its line, found before the line's length is (in a line
 * too long, among the bytes read of it by the time that shows: its first SESSION_LINE_BUFFER
 * at least, more with a larger buffer): a text file has none, and /dev/zero or a binary
 * file ends at its first. A source that is a stream (session_source_t.stream: a pipe, FIFO
 * or terminal) ends when its writers close, and a writer that stopped mid-line looks the
 * same, so there a last line without its newline is an error; a regular file's last line
 * needs none.
 *
 * Every error names the file and line, and the column when one field is at fault:
 *   session.csv:57: column 'gyro_y': not a number: "abc"
 * Once an error is reported the reader stays in the error state.
 *
 * The caller's buffer sets what a line costs in RAM, and with it the two configurations:
 *   - SESSION_LINE_BUFFER bytes or more (the host gives 16 times SESSION_MAX_LINE, for fewer
 *     reads): every line is held whole and taken apart in place, and the header's names are
 *     all checked against each other;
 *   - less (the emulated targets' EMU_SESSION_BUFFER, 512 bytes): a line passes through the
 *     buffer in pieces, so lines of any accepted length cost no more RAM, at two prices
 *     that no session writer pays: a field the reader converts must fit in the buffer,
 *     from its first non-blank byte to its separator, or it is "field too long"; and
 *     duplicate names are found among the columns looked for only, an ignored column's
 *     name being gone by the time a later one is read.
 * Everything else, every message included, is the same in both. One more difference is the
 * caller's choice: a non-increasing t is printed by session_stream_config_t.format_time (the
 * host's: the shortest %g that reads back as the same double), or as written without one
 * (the targets have no printf; the same text for anything a writer produces). */
#ifndef ARMPOSE_SESSION_STREAM_H
#define ARMPOSE_SESSION_STREAM_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* Longest accepted line, without its line ending. A row of the simulator's ~60 columns is
 * about 1.5 kB; anything near this limit is not a session file. */
#define SESSION_MAX_LINE 65536u
/* Most header fields accepted; it bounds the one-off duplicate check (quadratic). */
#define SESSION_MAX_COLUMNS 1024u
/* A buffer this large holds every accepted line whole, its CR and LF included. */
#define SESSION_LINE_BUFFER (SESSION_MAX_LINE + 2u)
/* The smallest buffer the reader takes: room for a looked-for name with blanks around. */
#define SESSION_MIN_BUFFER 64u
/* Room for t's text in messages: as written (cut to 63 characters), or format_time's. */
#define SESSION_TIME_TEXT 64u

typedef enum {
    SESSION_OK = 0,
    SESSION_END,  /* no more rows; not an error */
    SESSION_ERROR /* see session_stream_error() */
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
/* Every column a reader can look for, by slot: the SI mode's session_column_t, then from
 * SESSION_SLOT_ADC_FIRST the count sums by channel. */
#define SESSION_SLOT_ADC_FIRST ((unsigned)SESSION_COL_COUNT)
#define SESSION_SLOT_COUNT (SESSION_SLOT_ADC_FIRST + SESSION_ADC_COLUMNS)

typedef enum {
    SESSION_MODE_SI = 0, /* the estimator's SI inputs (docs/host-simulator.md) */
    SESSION_MODE_ADC,    /* t, the robot pose and the raw ADC count sums */
    /* The SI mode, and the adc_* columns that are present read as numbers (not checked as
     * counts): the emulated profile's front-end cost, which needs the sums of an SI replay. */
    SESSION_MODE_SI_PLUS_ADC
} session_mode_t;

/* Where the bytes come from. read returns how many it put into buffer (at most size), 0 at
 * the end of the input, or a negative value on a read error, after pointing error at what
 * went wrong if it knows. A short read is not the end: the end is a read that returns 0. */
typedef struct session_source session_source_t;
struct session_source {
    int32_t (*read)(session_source_t *source, char *buffer, uint32_t size);
    void *context;     /* the callback's: a FILE, a semihosting handle */
    bool stream;       /* the end may be a writer that stopped (see above) */
    const char *error; /* set by read on failure, or left NULL */
};

/* Writes t as a message shows it, terminated, into out[SESSION_TIME_TEXT]. */
typedef void (*session_time_format_t)(char *out, double t);

typedef struct {
    char *buffer;                      /* the caller's; NULL stands for a failed allocation */
    size_t size;                       /* bytes, SESSION_MIN_BUFFER or more */
    session_time_format_t format_time; /* NULL: t as written */
} session_stream_config_t;

typedef struct {
    unsigned long line; /* 1-based; 0 when the error is not about a line */
    long column;        /* 1-based field number; 0 when not about one field */
    char message[512];  /* complete: "NAME:LINE: column 'x': ..." */
} session_error_t;

/* One data row, by slot: the columns the mode reads; every other value 0. */
typedef struct {
    double value[SESSION_SLOT_COUNT];
    /* ADC mode only (0 otherwise): t in whole microseconds, the count sums. */
    uint64_t time_us;
    uint32_t adc[SESSION_ADC_COLUMNS];
} session_values_t;

/* The reader's state: 896 bytes on the Cortex-M targets, 976 on x86-64, besides the
 * caller's buffer (the targets' 512 bytes, the host's 1 MiB) and the caller's 312-byte row.
 * Read-only for the caller, but for `opened`, which one that frees the buffer clears. */
typedef struct {
    session_source_t *source; /* not owned */
    const char *name;         /* for messages, as given; not copied */
    session_mode_t mode;
    session_time_format_t format_time;
    char *buffer; /* the window on the input: [start, end) is unread */
    size_t size;
    size_t start;
    size_t end;
    bool eof;
    bool nul_read; /* some byte read so far was a NUL */
    bool failed;
    bool opened; /* the header was read */
    /* The current line. Its bytes still held start at line_start; line_dropped more went
     * before them (a line in pieces). [line_start, scanned) was searched for its end and
     * NUL; once it is whole, its text ends at stop (CR excluded) and the next line starts
     * at next. */
    size_t line_start;
    size_t line_dropped;
    size_t scanned;
    size_t stop;
    size_t next;
    size_t nul_at; /* 1-based byte of its first NUL, 0 if none seen */
    bool whole;
    bool checked;                     /* its NUL and length rules were applied */
    bool unterminated;                /* it ended with the input, without a newline */
    unsigned long line;               /* lines taken so far: the current one's number */
    unsigned long pending_blank_line; /* first blank line after the header, if any */
    uint32_t field_count;             /* of the header */
    /* 1-based field number of each slot looked for, 0 if absent or not looked for. */
    uint32_t slot_field[SESSION_SLOT_COUNT];
    uint8_t order[SESSION_SLOT_COUNT]; /* the slots present, by field number */
    uint8_t present;
    bool have_previous_t;
    double previous_t;
    char t_text[SESSION_TIME_TEXT]; /* this row's t as written */
    char previous_t_text[SESSION_TIME_TEXT];
    session_error_t error;
} session_stream_t;

/* Reads comments and the header. `name` is used in messages as given (the host escapes it
 * first). source NULL is the error "no file". */
session_status_t session_stream_open(session_stream_t *stream, session_source_t *source,
                                     const session_stream_config_t *config, const char *name,
                                     session_mode_t mode);
/* SESSION_OK with *values filled, SESSION_END after the last row (and again), or
 * SESSION_ERROR (and again). */
session_status_t session_stream_next(session_stream_t *stream, session_values_t *values);
/* Whether the header has the column of this slot and the mode reads it. */
bool session_stream_has(const session_stream_t *stream, unsigned slot);
const session_error_t *session_stream_error(const session_stream_t *stream);

const char *session_column_name(session_column_t column);
/* "adc_acc_a_x" ... "adc_gyro_ref_z" for channel 0 .. SESSION_ADC_COLUMNS - 1, else "?". */
const char *session_adc_column_name(unsigned channel);

#endif
