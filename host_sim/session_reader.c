/* Session CSV reader: see session_reader.h for the accepted layout.
 *
 * Speed is the point of most of the structure here: the file is read in large chunks into
 * one buffer and rows are taken apart in place in one pass; a required field is converted
 * where it starts (the conversion finds its end), ignored fields are stepped over, and the
 * ignored tail of a row is only counted. Numbers are converted by replay/number_text,
 * the parser the emulated target uses too (no strtod: several times slower, and locale
 * dependent). Nothing in the input is trusted: every length is checked before use and every
 * failure ends in a message naming the file, line and column. */
#include "session_reader.h"

#include "number_text.h"
#include "replay_frame.h"
#include "sim_input.h"
#include "sim_text.h"

#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>

#define SLOT_NONE 0xffu
/* Large reads amortise the calls; more than one line, so that a refill after moving the
 * unread rest of a line to the front always has room to complete it. */
#define BUFFER_BYTES (16u * SESSION_MAX_LINE)
/* How much of an offending field a message quotes. */
#define QUOTE_MAX 40u

#define SLOT_ADC_FIRST SESSION_COL_COUNT

/* By slot: the SI mode's columns, then the count sums in SENSOR_CHANNEL_* order. */
static const char *const column_names[SESSION_SLOT_COUNT] = {
    "t",
    "gyro_x", "gyro_y", "gyro_z",
    "acc_a_x", "acc_a_y", "acc_a_z",
    "acc_b_x", "acc_b_y", "acc_b_z",
    "wrist_x", "wrist_y", "wrist_z",
    "hand_q0", "hand_q1", "hand_q2", "hand_q3",
    "adc_acc_a_x", "adc_acc_a_y", "adc_acc_a_z", "adc_acc_a_x2",
    "adc_acc_b_x", "adc_acc_b_y", "adc_acc_b_z", "adc_acc_b_x2",
    "adc_gyro_x", "adc_gyro_y", "adc_gyro_z",
    "adc_gyro_ref_x", "adc_gyro_ref_y", "adc_gyro_ref_z",
};

const char *session_column_name(session_column_t column)
{
    if ((unsigned)column >= SESSION_COL_COUNT) {
        return "?";
    }
    return column_names[column];
}

const char *session_adc_column_name(unsigned channel)
{
    return channel < SESSION_ADC_COLUMNS ? column_names[SLOT_ADC_FIRST + channel] : "?";
}

/* The columns a mode reads; every other column is ignored, unconverted. */
static bool slot_wanted(session_mode_t mode, unsigned slot)
{
    if (mode == SESSION_MODE_SI) {
        return slot < SESSION_COL_COUNT;
    }
    return slot == SESSION_COL_T ||
           (slot >= SESSION_COL_WRIST_X && slot <= SESSION_COL_HAND_Q3) ||
           (slot >= SLOT_ADC_FIRST && slot < SESSION_SLOT_COUNT);
}

/* ---------------------------------------------------------------------------------------
 * Errors */

/* Quotes a field for a message: bounded, and with control and non-ASCII bytes escaped so a
 * binary file cannot garble the terminal. */
static void quote_field(char *out, size_t out_size, const char *text, size_t length,
                        char quote)
{
    static const char hex[] = "0123456789abcdef";
    size_t used = 0;
    size_t i;
    bool truncated = length > QUOTE_MAX;
    size_t shown = truncated ? QUOTE_MAX : length;

    /* Worst case per byte is 4 output characters; out_size is sized by the callers. */
    out[used++] = quote;
    for (i = 0; i < shown && used + 8 < out_size; i++) {
        unsigned char c = (unsigned char)text[i];
        if (c == (unsigned char)quote || c == '\\') {
            out[used++] = '\\';
            out[used++] = (char)c;
        } else if (c < 0x20 || c >= 0x7f) {
            out[used++] = '\\';
            out[used++] = 'x';
            out[used++] = hex[c >> 4];
            out[used++] = hex[c & 0xfu];
        } else {
            out[used++] = (char)c;
        }
    }
    out[used++] = quote;
    if (truncated && used + 4 < out_size) {
        memcpy(out + used, "...", 3);
        used += 3;
    }
    out[used] = '\0';
}

#if defined(__GNUC__)
__attribute__((format(printf, 4, 5)))
#endif
static session_status_t fail(session_reader_t *reader, unsigned long line, long column,
                             const char *format, ...)
{
    session_error_t *error = &reader->error;
    int prefix;
    va_list args;

    error->line = line;
    error->column = column;
    if (line > 0) {
        prefix = snprintf(error->message, sizeof error->message, "%s:%lu: ", reader->name,
                          line);
    } else {
        prefix = snprintf(error->message, sizeof error->message, "%s: ", reader->name);
    }
    if (prefix < 0 || (size_t)prefix >= sizeof error->message) {
        prefix = 0;
    }
    va_start(args, format);
    (void)vsnprintf(error->message + prefix, sizeof error->message - (size_t)prefix, format,
                    args);
    va_end(args);
    reader->failed = true;
    return SESSION_ERROR;
}

/* Shortest %g form that reads back as the same double, so that "t=0.119" is printed as
 * written and not as 0.11899999999999999. */
static void format_shortest(char *out, size_t out_size, double value)
{
    int precision;
    for (precision = 1; precision < 17; precision++) {
        (void)snprintf(out, out_size, "%.*g", precision, value);
        if (strtod(out, NULL) == value) {
            return;
        }
    }
    (void)snprintf(out, out_size, "%.17g", value);
}

/* ---------------------------------------------------------------------------------------
 * Lines */

/* A NUL is never text: left alone it would end a C string, or a strtod, early and so hide
 * the rest of its line. */
static session_status_t nul_error(session_reader_t *reader, unsigned long line,
                                  const char *line_start, const char *nul)
{
    return fail(reader, line, 0, "NUL byte (byte %lu of the line): not a text file",
                (unsigned long)(nul - line_start) + 1);
}

/* Next line without its ending, in place in the buffer (valid until the next call). */
static session_status_t read_line(session_reader_t *reader, char **line, size_t *length)
{
    for (;;) {
        char *begin = reader->buffer + reader->start;
        size_t available = reader->end - reader->start;
        char *newline = memchr(begin, '\n', available);
        size_t n;

        if (newline == NULL && reader->eof && available > 0 && reader->stream) {
            return fail(reader, reader->line + 1, 0,
                        "the input ended inside this line (cut short?): the last line of a "
                        "pipe, FIFO or terminal must end with a newline");
        }
        if (newline != NULL || (reader->eof && available > 0)) {
            size_t line_length = newline != NULL ? (size_t)(newline - begin) : available;
            const char *nul = reader->nul_read ? memchr(begin, '\0', line_length) : NULL;
            reader->start += newline != NULL ? line_length + 1 : line_length;
            reader->line++;
            if (nul != NULL) {
                return nul_error(reader, reader->line, begin, nul);
            }
            if (line_length > 0 && begin[line_length - 1] == '\r') {
                line_length--;    /* CRLF */
            }
            if (line_length > SESSION_MAX_LINE) {
                return fail(reader, reader->line, 0, "line longer than %u bytes",
                            SESSION_MAX_LINE);
            }
            *line = begin;
            *length = line_length;
            return SESSION_OK;
        }
        if (reader->eof) {
            return SESSION_END;
        }
        /* +1 for a CR that may still precede the newline. */
        if (available > SESSION_MAX_LINE + 1) {
            /* Binary data has no line ends either: its NUL says better what it is. */
            const char *nul = reader->nul_read ? memchr(begin, '\0', available) : NULL;
            if (nul != NULL) {
                return nul_error(reader, reader->line + 1, begin, nul);
            }
            return fail(reader, reader->line + 1, 0, "line longer than %u bytes",
                        SESSION_MAX_LINE);
        }
        if (reader->start > 0) {
            memmove(reader->buffer, begin, available);
            reader->start = 0;
            reader->end = available;
        }
        /* fread returns less than asked only at the end of the input or on an error: a pipe
         * or FIFO that delivers a line in pieces is read on until its line end or its end.
         * The end is a read that returns nothing, never a short one. */
        n = fread(reader->buffer + reader->end, 1, reader->capacity - reader->end,
                  reader->file);
        /* One pass over what was read, while it is in the cache, so that the lines need
         * the search only in a file that has a NUL at all. */
        if (n > 0 && !reader->nul_read && memchr(reader->buffer + reader->end, '\0', n)) {
            reader->nul_read = true;
        }
        reader->end += n;
        if (n == 0) {
            if (ferror(reader->file)) {
                int saved = errno;
                return fail(reader, 0, 0, "read error: %s",
                            saved != 0 ? strerror(saved) : "I/O error");
            }
            reader->eof = true;
        }
    }
}

static bool is_blank(char c)
{
    return c == ' ' || c == '\t';
}

static void trim(const char **begin, const char **end)
{
    while (*begin < *end && is_blank(**begin)) {
        (*begin)++;
    }
    while (*end > *begin && is_blank((*end)[-1])) {
        (*end)--;
    }
}

static bool is_blank_line(const char *line, size_t length)
{
    size_t i;
    for (i = 0; i < length; i++) {
        if (!is_blank(line[i])) {
            return false;
        }
    }
    return true;
}

/* '#' after optional blanks, like the Python reader. */
static bool is_comment_line(const char *line, size_t length)
{
    size_t i = 0;
    while (i < length && is_blank(line[i])) {
        i++;
    }
    return i < length && line[i] == '#';
}

/* A branch-free count the compiler can vectorise; rows end in dozens of ignored fields. */
static size_t count_commas(const char *text, size_t length)
{
    size_t count = 0;
    size_t i;
    for (i = 0; i < length; i++) {
        count += text[i] == ',';
    }
    return count;
}

static size_t count_fields(const char *line, size_t length)
{
    return count_commas(line, length) + 1;
}

/* ---------------------------------------------------------------------------------------
 * Header */

typedef struct {
    const char *text;
    size_t length;
} name_t;

static session_status_t check_names(session_reader_t *reader, const name_t *names)
{
    size_t i;
    size_t j;
    for (i = 0; i < reader->field_count; i++) {
        if (names[i].length == 0) {
            return fail(reader, reader->line, (long)i + 1, "field %lu has an empty column name",
                        (unsigned long)i + 1);
        }
        if (names[i].text[0] == '"') {
            return fail(reader, reader->line, (long)i + 1,
                        "field %lu: quoted column names are not supported",
                        (unsigned long)i + 1);
        }
        /* Quadratic, once per file, over ~60 names: cheaper than anything cleverer. */
        for (j = 0; j < i; j++) {
            if (names[j].length == names[i].length &&
                memcmp(names[j].text, names[i].text, names[i].length) == 0) {
                char quoted[QUOTE_MAX * 4 + 8];
                quote_field(quoted, sizeof quoted, names[i].text, names[i].length, '\'');
                return fail(reader, reader->line, (long)i + 1,
                            "duplicate column %s (fields %lu and %lu)", quoted,
                            (unsigned long)j + 1, (unsigned long)i + 1);
            }
        }
    }
    return SESSION_OK;
}

static session_status_t parse_header(session_reader_t *reader, const char *line,
                                     size_t length)
{
    const char *p = line;
    const char *const end = line + length;
    size_t field = 0;
    size_t i;
    name_t *names;
    session_status_t status;
    char missing[SESSION_SLOT_COUNT * 20];
    size_t missing_count = 0;
    size_t missing_used = 0;

    reader->field_count = count_fields(line, length);
    if (reader->field_count > SESSION_MAX_COLUMNS) {
        return fail(reader, reader->line, 0, "%lu columns, at most %u are supported",
                    (unsigned long)reader->field_count, SESSION_MAX_COLUMNS);
    }
    reader->field_slot = malloc(reader->field_count);
    names = malloc(reader->field_count * sizeof *names);
    if (reader->field_slot == NULL || names == NULL) {
        free(names);
        return fail(reader, reader->line, 0, "out of memory");
    }
    for (;;) {
        const char *comma = memchr(p, ',', (size_t)(end - p));
        const char *name = p;
        const char *name_end = comma != NULL ? comma : end;
        trim(&name, &name_end);
        names[field].text = name;
        names[field].length = (size_t)(name_end - name);
        field++;
        if (comma == NULL) {
            break;
        }
        p = comma + 1;
    }
    /* Same rules as the Python reader (scripts/armpose/session.py): a malformed header is
     * rejected even where it only concerns columns that would be ignored, since it means
     * the writer was broken. */
    status = check_names(reader, names);
    if (status != SESSION_OK) {
        free(names);
        return status;
    }

    for (i = 0; i < SESSION_SLOT_COUNT; i++) {
        reader->slot_field[i] = 0;
    }
    for (field = 0; field < reader->field_count; field++) {
        unsigned slot;
        reader->field_slot[field] = SLOT_NONE;
        for (slot = 0; slot < SESSION_SLOT_COUNT; slot++) {
            if (slot_wanted(reader->mode, slot) &&
                strlen(column_names[slot]) == names[field].length &&
                memcmp(column_names[slot], names[field].text, names[field].length) == 0) {
                reader->field_slot[field] = (uint8_t)slot;
                reader->slot_field[slot] = (long)field + 1;
                reader->last_required_field = field;
                break;
            }
        }
    }
    free(names);

    missing[0] = '\0';
    for (i = 0; i < SESSION_SLOT_COUNT; i++) {
        if (slot_wanted(reader->mode, (unsigned)i) && reader->slot_field[i] == 0) {
            int n = snprintf(missing + missing_used, sizeof missing - missing_used, "%s'%s'",
                             missing_count > 0 ? ", " : "", column_names[i]);
            if (n > 0 && (size_t)n < sizeof missing - missing_used) {
                missing_used += (size_t)n;
            }
            missing_count++;
        }
    }
    if (missing_count > 0) {
        return fail(reader, reader->line, 0, "missing column%s %s",
                    missing_count > 1 ? "s" : "", missing);
    }
    return SESSION_OK;
}

session_status_t session_reader_open(session_reader_t *reader, FILE *file, const char *name)
{
    return session_reader_open_mode(reader, file, name, SESSION_MODE_SI);
}

session_status_t session_reader_open_mode(session_reader_t *reader, FILE *file,
                                          const char *name, session_mode_t mode)
{
    char *line = NULL;
    size_t length = 0;
    session_status_t status;

    memset(reader, 0, sizeof *reader);
    (void)sim_text_escape_string(reader->name, sizeof reader->name,
                                 name != NULL ? name : "session");
    reader->file = file;
    reader->mode = mode;
    if (file == NULL) {
        return fail(reader, 0, 0, "no file");
    }
    reader->stream = sim_input_is_stream(file);
    reader->capacity = BUFFER_BYTES;
    reader->buffer = malloc(reader->capacity);
    if (reader->buffer == NULL) {
        return fail(reader, 0, 0, "out of memory");
    }

    for (;;) {
        status = read_line(reader, &line, &length);
        if (status == SESSION_ERROR) {
            return status;
        }
        if (status == SESSION_END) {
            return fail(reader, 0, 0, reader->line == 0
                                          ? "empty file: no header row"
                                          : "no header row (only comments or blank lines)");
        }
        /* An editor's byte order mark: harmless, but it would end up in the first name. */
        if (reader->line == 1 && length >= 3 && memcmp(line, "\xef\xbb\xbf", 3) == 0) {
            line += 3;
            length -= 3;
        }
        if (is_comment_line(line, length) || is_blank_line(line, length)) {
            continue;
        }
        return parse_header(reader, line, length);
    }
}

/* ---------------------------------------------------------------------------------------
 * Rows */

static float to_float(double value)
{
    /* Out-of-range double to float conversion is undefined behaviour in C; such a value is
     * as unusable as inf, so it becomes inf and the estimator rejects the sample. */
    if (value > (double)FLT_MAX) {
        return INFINITY;
    }
    if (value < -(double)FLT_MAX) {
        return -INFINITY;
    }
    return (float)value;
}

static session_status_t field_count_error(session_reader_t *reader, size_t fields)
{
    return fail(reader, reader->line, 0, "%lu field%s, the header has %lu%s",
                (unsigned long)fields, fields == 1 ? "" : "s",
                (unsigned long)reader->field_count,
                reader->eof && reader->start == reader->end && fields < reader->field_count
                    ? " (truncated file?)"
                    : "");
}

/* problem: what is wrong with the value, NULL for "not a number" (or "empty value"). */
static session_status_t bad_value(session_reader_t *reader, const char *line, size_t length,
                                  size_t field, const char *text, const char *text_end,
                                  const char *problem)
{
    char quoted[QUOTE_MAX * 4 + 8];
    size_t fields = count_fields(line, length);
    /* A wrong field count explains a bad value better than the value itself. */
    if (fields != reader->field_count) {
        return field_count_error(reader, fields);
    }
    quote_field(quoted, sizeof quoted, text, (size_t)(text_end - text), '"');
    return fail(reader, reader->line, (long)field + 1, "column '%s': %s: %s",
                column_names[reader->field_slot[field]],
                problem != NULL        ? problem
                : text == text_end     ? "empty value"
                                       : "not a number",
                quoted);
}

static session_status_t parse_row(session_reader_t *reader, const char *line, size_t length,
                                  session_row_t *row)
{
    double values[SESSION_SLOT_COUNT];
    const char *t_text = line;    /* the t field as written, for a range message */
    size_t t_length = 0;
    const char *p = line;
    const char *const end = line + length;
    size_t field = 0;
    estimator_sample_t *s = &row->sample;

    /* One pass: a required field is converted where it starts and the conversion's stop
     * is the field's end, so only the ignored fields need a search for the comma. */
    for (;;) {
        unsigned slot;
        if (field >= reader->field_count) {
            return field_count_error(reader, count_fields(line, length));
        }
        slot = reader->field_slot[field];
        if (field > reader->last_required_field) {
            /* Only ignored fields are left: they need counting, not splitting. */
            field += count_commas(p, (size_t)(end - p)) + 1;
            break;
        }
        if (slot == SLOT_NONE) {
            const char *comma = memchr(p, ',', (size_t)(end - p));
            p = comma != NULL ? comma : end;
        } else {
            const char *text = p;
            const char *stop;
            size_t taken;
            while (text < end && is_blank(*text)) {
                text++;
            }
            taken = number_text_scan_double(text, (size_t)(end - text), &values[slot]);
            stop = text + taken;
            while (stop < end && is_blank(*stop)) {
                stop++;
            }
            if (taken == 0 || (stop < end && *stop != ',')) {
                /* Not a number, or more than one thing in the field: quote it trimmed. */
                const char *comma = memchr(p, ',', (size_t)(end - p));
                const char *text_end = comma != NULL ? comma : end;
                trim(&text, &text_end);
                return bad_value(reader, line, length, field, text, text_end, NULL);
            }
            if (slot >= SLOT_ADC_FIRST) {
                uint32_t count;
                if (!replay_frame_count(text, taken, &count)) {
                    return bad_value(reader, line, length, field, text, text + taken,
                                     "not a count (0..4294967295, digits only)");
                }
                row->adc[slot - SLOT_ADC_FIRST] = count;
            } else if (slot == SESSION_COL_T) {
                t_text = text;
                t_length = taken;
            }
            p = stop;
        }
        field++;
        if (p == end) {
            break;
        }
        p++;                      /* the comma; an empty last field follows a final one */
    }
    if (field != reader->field_count) {
        return field_count_error(reader, field);
    }

    if (!isfinite(values[SESSION_COL_T])) {
        char quoted[QUOTE_MAX * 4 + 8];
        (void)snprintf(quoted, sizeof quoted, "%g", values[SESSION_COL_T]);
        return fail(reader, reader->line, reader->slot_field[SESSION_COL_T],
                    "column 't': time must be finite, got %s", quoted);
    }
    if (reader->have_previous_t && !(values[SESSION_COL_T] > reader->previous_t)) {
        char now[32];
        char before[32];
        format_shortest(now, sizeof now, values[SESSION_COL_T]);
        format_shortest(before, sizeof before, reader->previous_t);
        return fail(reader, reader->line, reader->slot_field[SESSION_COL_T],
                    "t=%s does not increase (previous %s)", now, before);
    }
    row->time_us = 0;
    if (reader->mode == SESSION_MODE_ADC &&
        !replay_frame_time_us(values[SESSION_COL_T], &row->time_us)) {
        return fail(reader, reader->line, reader->slot_field[SESSION_COL_T],
                    "column 't': ADC mode needs 0 <= t < 2^53 us, got %.*s",
                    (int)(t_length < QUOTE_MAX ? t_length : QUOTE_MAX), t_text);
    }
    reader->have_previous_t = true;
    reader->previous_t = values[SESSION_COL_T];

    row->t = values[SESSION_COL_T];
    s->dt_s = 0.0f;
    s->sensor_flags = 0;
    s->wrist_m.x = to_float(values[SESSION_COL_WRIST_X]);
    s->wrist_m.y = to_float(values[SESSION_COL_WRIST_Y]);
    s->wrist_m.z = to_float(values[SESSION_COL_WRIST_Z]);
    s->hand.w = to_float(values[SESSION_COL_HAND_Q0]);
    s->hand.x = to_float(values[SESSION_COL_HAND_Q1]);
    s->hand.y = to_float(values[SESSION_COL_HAND_Q2]);
    s->hand.z = to_float(values[SESSION_COL_HAND_Q3]);
    if (reader->mode == SESSION_MODE_ADC) {
        /* The front end makes these from the counts; the SI columns were not read. */
        s->gyro_radps = (vec3_t){0.0f, 0.0f, 0.0f};
        s->accel_a_mps2 = (vec3_t){0.0f, 0.0f, 0.0f};
        s->accel_b_mps2 = (vec3_t){0.0f, 0.0f, 0.0f};
        return SESSION_OK;
    }
    memset(row->adc, 0, sizeof row->adc);
    s->gyro_radps.x = to_float(values[SESSION_COL_GYRO_X]);
    s->gyro_radps.y = to_float(values[SESSION_COL_GYRO_Y]);
    s->gyro_radps.z = to_float(values[SESSION_COL_GYRO_Z]);
    s->accel_a_mps2.x = to_float(values[SESSION_COL_ACC_A_X]);
    s->accel_a_mps2.y = to_float(values[SESSION_COL_ACC_A_Y]);
    s->accel_a_mps2.z = to_float(values[SESSION_COL_ACC_A_Z]);
    s->accel_b_mps2.x = to_float(values[SESSION_COL_ACC_B_X]);
    s->accel_b_mps2.y = to_float(values[SESSION_COL_ACC_B_Y]);
    s->accel_b_mps2.z = to_float(values[SESSION_COL_ACC_B_Z]);
    return SESSION_OK;
}

session_status_t session_reader_next(session_reader_t *reader, session_row_t *row)
{
    char *line = NULL;
    size_t length = 0;

    if (reader->failed) {
        return SESSION_ERROR;
    }
    if (reader->field_slot == NULL) {
        return fail(reader, 0, 0, "reader used without a successful open");
    }
    for (;;) {
        session_status_t status = read_line(reader, &line, &length);
        if (status != SESSION_OK) {
            return status;
        }
        if (is_blank_line(line, length)) {
            if (reader->pending_blank_line == 0) {
                reader->pending_blank_line = reader->line;
            }
            continue;
        }
        if (reader->pending_blank_line != 0) {
            return fail(reader, reader->pending_blank_line, 0,
                        "blank line inside the data (more rows follow at line %lu)",
                        reader->line);
        }
        if (is_comment_line(line, length)) {
            return fail(reader, reader->line, 0,
                        "comment lines are only allowed before the header");
        }
        return parse_row(reader, line, length, row);
    }
}

const session_error_t *session_reader_error(const session_reader_t *reader)
{
    return &reader->error;
}

void session_reader_close(session_reader_t *reader)
{
    free(reader->buffer);
    free(reader->field_slot);
    reader->buffer = NULL;
    reader->field_slot = NULL;
    reader->capacity = 0;
    reader->start = 0;
    reader->end = 0;
}
