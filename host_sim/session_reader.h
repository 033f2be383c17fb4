/* The session CSV reader of the host simulator: replay/session_stream.h (the format, the
 * modes, every message) over a FILE, with the host's large buffer, the escaped file name, a
 * pipe's end rule and the shortest round-trip text of a non-increasing t, and rows as the
 * estimator's float sample. */
#ifndef ARMPOSE_SESSION_READER_H
#define ARMPOSE_SESSION_READER_H

#include <stdint.h>
#include <stdio.h>

#include "armpose/estimator.h"
#include "session_stream.h"

typedef struct {
    double t; /* s, finite, strictly increasing */
    /* Every sensor field filled; dt_s and sensor_flags are left 0 for the caller, which
     * knows the previous sample's time. ADC mode: only wrist_m and hand, the rest 0. A
     * value beyond the float range becomes +-inf, which the estimator rejects like inf. */
    estimator_sample_t sample;
    /* ADC mode only (0 otherwise): t in whole microseconds, the count sums. */
    uint64_t time_us;
    uint32_t adc[SESSION_ADC_COLUMNS];
} session_row_t;

typedef struct {
    /* The reader proper: its field_count and slot_field describe the header, its line is
     * that of the last row returned. */
    session_stream_t stream;
    session_source_t source; /* over the FILE, which is not owned */
    char *buffer;            /* 16 * SESSION_MAX_LINE bytes: large reads amortise calls */
    char name[256];          /* as sim_text.h escapes it, cut to fit */
} session_reader_t;

/* Reads comments and the header. `name` is used in messages (copied escaped, as
 * sim_text.h does it, and cut to fit).
 * On SESSION_ERROR the error is set; session_reader_close must be called in every case. */
session_status_t session_reader_open(session_reader_t *reader, FILE *file, const char *name);
/* The same, in the given mode (session_reader_open is SESSION_MODE_SI). */
session_status_t session_reader_open_mode(session_reader_t *reader, FILE *file, const char *name,
                                          session_mode_t mode);
/* SESSION_OK with *row filled, SESSION_END after the last row, or SESSION_ERROR. */
session_status_t session_reader_next(session_reader_t *reader, session_row_t *row);
const session_error_t *session_reader_error(const session_reader_t *reader);
/* Frees the buffer; does not close the FILE. Safe on a zeroed or failed reader. */
void session_reader_close(session_reader_t *reader);

#endif
