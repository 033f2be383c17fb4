/* Session CSV reader over a FILE: see session_reader.h. */
#include "session_reader.h"

#include "session_sample.h"
#include "sim_input.h"
#include "sim_text.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

/* More than one line, so that a line is always held whole (SESSION_LINE_BUFFER). */
#define BUFFER_BYTES (16u * SESSION_MAX_LINE)

/* fread returns less than asked only at the end of the input or on an error: a pipe or
 * FIFO that delivers a line in pieces is read on until its line end or its end. */
static int32_t read_file(session_source_t *source, char *buffer, uint32_t size)
{
    FILE *file = source->context;
    size_t n = fread(buffer, 1, size, file);
    if (n == 0 && ferror(file)) {
        int saved = errno;
        source->error = saved != 0 ? strerror(saved) : "I/O error";
        return -1;
    }
    return (int32_t)n;
}

/* Shortest %g form that reads back as the same double, so that "t=0.119" is printed as
 * written and not as 0.11899999999999999. */
static void format_shortest(char *out, double value)
{
    char text[SESSION_TIME_TEXT];
    int precision;
    for (precision = 1; precision < 17; precision++) {
        (void)snprintf(text, sizeof text, "%.*g", precision, value);
        if (strtod(text, NULL) == value) {
            break;
        }
    }
    if (precision == 17) {
        (void)snprintf(text, sizeof text, "%.17g", value);
    }
    memcpy(out, text, sizeof text);
}

session_status_t session_reader_open(session_reader_t *reader, FILE *file, const char *name)
{
    return session_reader_open_mode(reader, file, name, SESSION_MODE_SI);
}

session_status_t session_reader_open_mode(session_reader_t *reader, FILE *file, const char *name,
                                          session_mode_t mode)
{
    session_stream_config_t config;

    memset(reader, 0, sizeof *reader);
    (void)sim_text_escape_string(reader->name, sizeof reader->name,
                                 name != NULL ? name : "session");
    if (file != NULL) {
        reader->source.read = read_file;
        reader->source.context = file;
        reader->source.stream = sim_input_is_stream(file);
        reader->buffer = malloc(BUFFER_BYTES);
    }
    config.buffer = reader->buffer;
    config.size = BUFFER_BYTES;
    config.format_time = format_shortest;
    return session_stream_open(&reader->stream, file != NULL ? &reader->source : NULL, &config,
                               reader->name, mode);
}

session_status_t session_reader_next(session_reader_t *reader, session_row_t *row)
{
    session_values_t values;
    session_status_t status = session_stream_next(&reader->stream, &values);

    if (status != SESSION_OK) {
        return status;
    }
    row->t = values.value[SESSION_COL_T];
    session_sample_from_row(&values, &row->sample);
    row->time_us = values.time_us;
    memcpy(row->adc, values.adc, sizeof row->adc);
    return SESSION_OK;
}

const session_error_t *session_reader_error(const session_reader_t *reader)
{
    return session_stream_error(&reader->stream);
}

void session_reader_close(session_reader_t *reader)
{
    free(reader->buffer);
    reader->buffer = NULL;
    /* The buffer is gone: a later next is the error of a reader never opened. */
    reader->stream.opened = false;
}
