/* Fuzz target: the session CSV reader (replay/session_stream.h, through
 * host_sim/session_reader.h) over a memory stream.
 *
 * Input: one header byte (bit 0: ADC mode, else the SI mode), then the file's bytes.
 *
 * Checked, whatever the bytes:
 *   - open gives OK or an error, next gives rows, then END for good, or an error that
 *     stays: nothing else, and no more rows than the file has lines;
 *   - an error's message is "NAME:LINE: ..." (or "NAME: ..." when it concerns no line)
 *     with a line the file has and a column within the row, fits its buffer, and is
 *     printable ASCII only: whatever the file holds is escaped before it is shown;
 *   - every accepted row against the file's text, split independently here: the line it
 *     came from (reader.stream.line) has as many fields as the header, each column the
 *     reader takes is a number of replay/number_text.h whose value the row holds (floats
 *     rounded as the reader promises: beyond the float range is +-inf), t is finite and
 *     strictly increasing, dt_s and sensor_flags are 0; in ADC mode the counts are the
 *     fields' digits, t is the frame time in whole microseconds and the SI values are 0; in
 *     the SI mode the counts and the frame time are 0. */
#define _POSIX_C_SOURCE 200809L

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fuzz_target.h"
#include "number_text.h"
#include "replay_frame.h"
#include "session_reader.h"

#define NAME "fuzz.csv"

/* The file's lines, as the reader splits them: at '\n', one '\r' before it dropped. */
typedef struct {
    const char *text;
    size_t length;
} line_t;

static line_t lines[1u << 16];

static size_t split_lines(const char *text, size_t size)
{
    size_t count = 0;
    size_t start = 0;
    while (start < size && count < sizeof lines / sizeof lines[0]) {
        const char *newline = memchr(text + start, '\n', size - start);
        size_t end = newline != NULL ? (size_t)(newline - text) : size;
        size_t length = end - start;
        if (length > 0 && text[end - 1] == '\r') {
            length--;
        }
        lines[count++] = (line_t){text + start, length};
        start = end + 1;
    }
    return count;
}

static bool printable(const char *message, size_t size)
{
    size_t n = strnlen(message, size);
    if (n == size) {
        return false; /* no terminator */
    }
    for (size_t i = 0; i < n; i++) {
        unsigned char c = (unsigned char)message[i];
        if (c < 0x20u || c > 0x7eu) {
            return false;
        }
    }
    return true;
}

static void check_error(const session_reader_t *reader, size_t line_count)
{
    const session_error_t *e = session_reader_error(reader);
    FUZZ_CHECK(printable(e->message, sizeof e->message));
    FUZZ_CHECK(strncmp(e->message, NAME ":", strlen(NAME ":")) == 0);
    FUZZ_CHECK(e->column >= 0);
    if (e->line == 0) {
        FUZZ_CHECK(strncmp(e->message, NAME ": ", strlen(NAME ": ")) == 0);
        FUZZ_CHECK(e->column == 0);
        return;
    }
    char prefix[64];
    (void)snprintf(prefix, sizeof prefix, NAME ":%lu: ", e->line);
    FUZZ_CHECK(strncmp(e->message, prefix, strlen(prefix)) == 0);
    FUZZ_CHECK(e->line <= line_count);
    if (e->column > 0) {
        FUZZ_CHECK((size_t)e->column <= SESSION_MAX_COLUMNS);
        FUZZ_CHECK(reader->stream.field_count == 0u ||
                   (size_t)e->column <= reader->stream.field_count);
    }
}

/* The field'th (0-based) comma-separated field of a line, blanks trimmed. */
static line_t field_of(line_t line, size_t field)
{
    const char *p = line.text;
    const char *end = line.text + line.length;
    for (size_t i = 0; i < field; i++) {
        const char *comma = memchr(p, ',', (size_t)(end - p));
        FUZZ_CHECK(comma != NULL);
        p = comma + 1;
    }
    const char *comma = memchr(p, ',', (size_t)(end - p));
    const char *stop = comma != NULL ? comma : end;
    while (p < stop && (*p == ' ' || *p == '\t')) {
        p++;
    }
    while (stop > p && (stop[-1] == ' ' || stop[-1] == '\t')) {
        stop--;
    }
    return (line_t){p, (size_t)(stop - p)};
}

static size_t fields_in(line_t line)
{
    size_t n = 1;
    for (size_t i = 0; i < line.length; i++) {
        n += line.text[i] == ',';
    }
    return n;
}

/* As the reader's promise: beyond the float range is +-inf, not undefined behaviour. */
static float as_float(double v)
{
    if (v > (double)FLT_MAX) {
        return INFINITY;
    }
    if (v < -(double)FLT_MAX) {
        return -INFINITY;
    }
    return (float)v;
}

static bool same_float(float a, float b)
{
    return (isnan(a) && isnan(b)) || memcmp(&a, &b, sizeof a) == 0;
}

static double column_value(const session_reader_t *reader, line_t line, unsigned slot)
{
    long field = reader->stream.slot_field[slot];
    FUZZ_CHECK(field >= 1 && (size_t)field <= reader->stream.field_count);
    line_t text = field_of(line, (size_t)field - 1u);
    double value = 0.0;
    FUZZ_CHECK(number_text_parse_double(text.text, text.length, &value));
    return value;
}

static void check_row(const session_reader_t *reader, const session_row_t *row, line_t line,
                      bool adc, bool have_previous, double previous_t)
{
    FUZZ_CHECK(fields_in(line) == reader->stream.field_count);
    FUZZ_CHECK(isfinite(row->t));
    FUZZ_CHECK(!have_previous || row->t > previous_t);
    FUZZ_CHECK(column_value(reader, line, SESSION_COL_T) == row->t);
    const estimator_sample_t *s = &row->sample;
    FUZZ_CHECK(s->dt_s == 0.0f && s->sensor_flags == 0u);

    const float *wrist_hand[7] = {&s->wrist_m.x, &s->wrist_m.y, &s->wrist_m.z, &s->hand.w,
                                  &s->hand.x,    &s->hand.y,    &s->hand.z};
    for (unsigned i = 0; i < 7u; i++) {
        double v = column_value(reader, line, SESSION_COL_WRIST_X + i);
        FUZZ_CHECK(same_float(*wrist_hand[i], as_float(v)));
    }
    const float *sensors[9] = {&s->gyro_radps.x,   &s->gyro_radps.y,   &s->gyro_radps.z,
                               &s->accel_a_mps2.x, &s->accel_a_mps2.y, &s->accel_a_mps2.z,
                               &s->accel_b_mps2.x, &s->accel_b_mps2.y, &s->accel_b_mps2.z};
    if (adc) {
        uint64_t us = 0;
        FUZZ_CHECK(replay_frame_time_us(row->t, &us));
        FUZZ_CHECK(row->time_us == us);
        for (unsigned i = 0; i < 9u; i++) {
            FUZZ_CHECK(*sensors[i] == 0.0f);
        }
        for (unsigned ch = 0; ch < SESSION_ADC_COLUMNS; ch++) {
            long field = reader->stream.slot_field[SESSION_COL_COUNT + ch];
            FUZZ_CHECK(field >= 1);
            line_t text = field_of(line, (size_t)field - 1u);
            uint32_t count = 0;
            FUZZ_CHECK(replay_frame_count(text.text, text.length, &count));
            FUZZ_CHECK(row->adc[ch] == count);
        }
        return;
    }
    FUZZ_CHECK(row->time_us == 0u);
    for (unsigned ch = 0; ch < SESSION_ADC_COLUMNS; ch++) {
        FUZZ_CHECK(row->adc[ch] == 0u);
    }
    for (unsigned i = 0; i < 9u; i++) {
        double v = column_value(reader, line, SESSION_COL_GYRO_X + i);
        FUZZ_CHECK(same_float(*sensors[i], as_float(v)));
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size == 0) {
        return 0;
    }
    const bool adc = (data[0] & 1u) != 0u;
    const char *text = (const char *)data + 1;
    const size_t text_size = size - 1u;
    size_t line_count = split_lines(text, text_size);
    if (line_count == sizeof lines / sizeof lines[0]) {
        return 0; /* more lines than the model keeps: not an input of this target */
    }

    /* fmemopen wants a buffer it may write to; in "r" mode it only reads. */
    FILE *file = fmemopen((void *)(uintptr_t)text, text_size, "r");
    FUZZ_CHECK(file != NULL);
    session_reader_t reader;
    session_status_t status =
        session_reader_open_mode(&reader, file, NAME, adc ? SESSION_MODE_ADC : SESSION_MODE_SI);
    FUZZ_CHECK(status == SESSION_OK || status == SESSION_ERROR);
    if (status == SESSION_ERROR) {
        check_error(&reader, line_count);
    } else {
        FUZZ_CHECK(reader.stream.field_count >= 1u &&
                   reader.stream.field_count <= SESSION_MAX_COLUMNS);
        bool have_previous = false;
        double previous_t = 0.0;
        size_t rows = 0;
        for (;;) {
            session_row_t row;
            memset(&row, 0x5a, sizeof row);
            status = session_reader_next(&reader, &row);
            if (status != SESSION_OK) {
                break;
            }
            rows++;
            FUZZ_CHECK(rows < line_count);
            FUZZ_CHECK(reader.stream.line >= 2u && reader.stream.line <= line_count);
            check_row(&reader, &row, lines[reader.stream.line - 1u], adc, have_previous,
                      previous_t);
            have_previous = true;
            previous_t = row.t;
        }
        FUZZ_CHECK(status == SESSION_END || status == SESSION_ERROR);
        if (status == SESSION_ERROR) {
            check_error(&reader, line_count);
        }
        /* The end and an error both stay. */
        session_row_t row;
        FUZZ_CHECK(session_reader_next(&reader, &row) == status);
    }
    session_reader_close(&reader);
    fclose(file);
    return 0;
}
