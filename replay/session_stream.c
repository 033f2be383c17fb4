/* Session CSV reader: see session_stream.h for the accepted layout.
 *
 * Speed on the host is the point of most of the structure here: the input is read in large
 * chunks and a row is taken apart in place in one pass; a required field is converted where
 * it starts (the conversion finds its end), ignored fields are stepped over, and the ignored
 * tail of a row is only counted. Numbers are converted by replay/number_text (no strtod:
 * several times slower, and locale dependent). The same steps take a line in pieces when it
 * is longer than the buffer: a step that runs out of held bytes asks for more, and the bytes
 * before the step's are dropped to make room. Nothing in the input is trusted: every length
 * is checked before use and every failure ends in a message naming the file, line and
 * column. */
#include "session_stream.h"

#include <math.h>
#include <string.h>

#include "number_text.h"
#include "replay_frame.h"

#define SLOT_NONE 0xffu
/* How much of an offending field a message quotes, and the room for it escaped: 4
 * characters a byte at worst, the quotes and the "...". */
#define QUOTE_MAX 40u
#define QUOTED_MAX (QUOTE_MAX * 4u + 8u)
/* The most one read asks for, well within the callback's int32_t. */
#define READ_MAX 0x40000000u

/* By slot: the SI mode's columns, then the count sums in SENSOR_CHANNEL_* order. */
static const char *const column_names[SESSION_SLOT_COUNT] = {
    "t",
    "gyro_x",
    "gyro_y",
    "gyro_z",
    "acc_a_x",
    "acc_a_y",
    "acc_a_z",
    "acc_b_x",
    "acc_b_y",
    "acc_b_z",
    "wrist_x",
    "wrist_y",
    "wrist_z",
    "hand_q0",
    "hand_q1",
    "hand_q2",
    "hand_q3",
    "adc_acc_a_x",
    "adc_acc_a_y",
    "adc_acc_a_z",
    "adc_acc_a_x2",
    "adc_acc_b_x",
    "adc_acc_b_y",
    "adc_acc_b_z",
    "adc_acc_b_x2",
    "adc_gyro_x",
    "adc_gyro_y",
    "adc_gyro_z",
    "adc_gyro_ref_x",
    "adc_gyro_ref_y",
    "adc_gyro_ref_z",
};

const char *session_column_name(session_column_t column)
{
    return (unsigned)column < SESSION_COL_COUNT ? column_names[column] : "?";
}

const char *session_adc_column_name(unsigned channel)
{
    return channel < SESSION_ADC_COLUMNS ? column_names[SESSION_SLOT_ADC_FIRST + channel] : "?";
}

/* The columns a mode reads; every other column is ignored, unconverted. */
static bool slot_wanted(session_mode_t mode, unsigned slot)
{
    if (mode == SESSION_MODE_SI) {
        return slot < SESSION_COL_COUNT;
    }
    if (mode == SESSION_MODE_SI_PLUS_ADC) {
        return slot < SESSION_SLOT_COUNT;
    }
    return slot == SESSION_COL_T || (slot >= SESSION_COL_WRIST_X && slot <= SESSION_COL_HAND_Q3) ||
           (slot >= SESSION_SLOT_ADC_FIRST && slot < SESSION_SLOT_COUNT);
}

static bool slot_required(session_mode_t mode, unsigned slot)
{
    return mode == SESSION_MODE_SI_PLUS_ADC ? slot < SESSION_COL_COUNT : slot_wanted(mode, slot);
}

bool session_stream_has(const session_stream_t *s, unsigned slot)
{
    return slot < SESSION_SLOT_COUNT && s->slot_field[slot] != 0;
}

const session_error_t *session_stream_error(const session_stream_t *s)
{
    return &s->error;
}

/* ---------------------------------------------------------------------------------------
 * Messages */

static void append(session_stream_t *s, const char *text, size_t length)
{
    char *message = s->error.message;
    size_t used = strlen(message);
    size_t room = sizeof s->error.message - 1u - used;
    if (length > room) {
        length = room;
    }
    memcpy(message + used, text, length);
    message[used + length] = '\0';
}

static void append_text(session_stream_t *s, const char *text)
{
    append(s, text, strlen(text));
}

static void append_unsigned(session_stream_t *s, uint64_t value)
{
    char digits[NUMBER_TEXT_UNSIGNED_MAX];
    append(s, digits, number_text_format_unsigned(digits, value));
}

/* Starts the message "NAME:LINE: " ("NAME: " for line 0); the caller appends the rest. */
static session_status_t fail_at(session_stream_t *s, unsigned long line, long column)
{
    s->failed = true;
    s->error.line = line;
    s->error.column = column;
    s->error.message[0] = '\0';
    append_text(s, s->name != NULL ? s->name : "");
    append_text(s, ":");
    if (line > 0) {
        append_unsigned(s, line);
        append_text(s, ":");
    }
    append_text(s, " ");
    return SESSION_ERROR;
}

static session_status_t fail(session_stream_t *s, unsigned long line, const char *text)
{
    (void)fail_at(s, line, 0);
    append_text(s, text);
    return SESSION_ERROR;
}

/* Quotes a field for a message: bounded, and with control and non-ASCII bytes escaped so a
 * binary file cannot garble the terminal. */
static void quote(char out[QUOTED_MAX], const char *text, size_t length, char mark)
{
    static const char hex[] = "0123456789abcdef";
    size_t used = 0;
    size_t i;

    out[used++] = mark;
    for (i = 0; i < length && i < QUOTE_MAX; i++) {
        unsigned char c = (unsigned char)text[i];
        if (c == (unsigned char)mark || c == '\\') {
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
    out[used++] = mark;
    if (length > QUOTE_MAX) {
        memcpy(out + used, "...", 3);
        used += 3;
    }
    out[used] = '\0';
}

/* What printf's %g prints for a non-finite double. */
static const char *non_finite_text(double value)
{
    if (isnan(value)) {
        return signbit(value) ? "-nan" : "nan";
    }
    return value < 0.0 ? "-inf" : "inf";
}

/* ---------------------------------------------------------------------------------------
 * Lines: the window on the input, and the rules every line follows */

static bool is_blank(char c)
{
    return c == ' ' || c == '\t';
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

/* Where the held text of the current line ends: its end once it is whole, else the end of
 * what was read, but before a CR there, which may be the line's own. Keeping that CR in the
 * buffer also means the CR of a CRLF is never among the bytes dropped. */
static size_t text_limit(const session_stream_t *s)
{
    if (s->whole) {
        return s->stop;
    }
    return s->end > s->start && s->buffer[s->end - 1u] == '\r' ? s->end - 1u : s->end;
}

/* Searches the bytes of the current line not searched yet: for its end, and for a NUL once
 * the input has one at all. */
static void scan_line(session_stream_t *s)
{
    const char *from = s->buffer + s->scanned;
    const char *newline = memchr(from, '\n', s->end - s->scanned);
    size_t stop = newline != NULL ? (size_t)(newline - s->buffer) : s->end;

    if (s->nul_read && s->nul_at == 0) {
        const char *nul = memchr(from, '\0', stop - s->scanned);
        if (nul != NULL) {
            s->nul_at = s->line_dropped + (size_t)(nul - (s->buffer + s->line_start)) + 1u;
        }
    }
    s->scanned = stop;
    if (newline == NULL && !s->eof) {
        return;
    }
    s->whole = true;
    s->unterminated = newline == NULL;
    s->next = newline != NULL ? stop + 1u : stop;
    if (stop > s->line_start && s->buffer[stop - 1u] == '\r') {
        stop--; /* CRLF, or a CR ending the input */
    }
    s->stop = stop;
}

/* The bytes of the line so far, with no end in sight, are more than a line may hold. */
static bool too_long(const session_stream_t *s)
{
    /* +1 for a CR that may still precede the newline. */
    return s->line_dropped + (s->end - s->line_start) > SESSION_MAX_LINE + 1u;
}

/* A NUL is never text: left alone it would end a C string, or a number, early and so hide
 * the rest of its line. It says better than the length what a binary file is. */
static session_status_t long_line(session_stream_t *s)
{
    (void)fail_at(s, s->line, 0);
    if (s->nul_at != 0) {
        append_text(s, "NUL byte (byte ");
        append_unsigned(s, s->nul_at);
        append_text(s, " of the line): not a text file");
    } else {
        append_text(s, "line longer than ");
        append_unsigned(s, SESSION_MAX_LINE);
        append_text(s, " bytes");
    }
    return SESSION_ERROR;
}

/* The rules of a whole line, the first broken one reported: a stream cut short inside it (a
 * writer that stopped), a NUL, its length. */
static session_status_t check_line(session_stream_t *s)
{
    s->checked = true;
    if (s->unterminated && s->source->stream) {
        return fail(s, s->line,
                    "the input ended inside this line (cut short?): the last line of a pipe, "
                    "FIFO or terminal must end with a newline");
    }
    if (s->nul_at != 0 || s->line_dropped + (s->stop - s->line_start) > SESSION_MAX_LINE) {
        return long_line(s);
    }
    return SESSION_OK;
}

/* Moves [keep, end) to the front, then reads behind it. The end is a read that returns
 * nothing, never a short one: a pipe or FIFO that delivers a line in pieces is read on until
 * its line end or its end. */
static session_status_t read_more(session_stream_t *s, size_t keep)
{
    size_t room;
    int32_t got;

    if (keep > 0) {
        if (keep > s->line_start) {
            s->line_dropped += keep - s->line_start;
            s->line_start = keep;
        }
        memmove(s->buffer, s->buffer + keep, s->end - keep);
        s->line_start -= keep;
        s->scanned -= keep;
        s->start -= keep;
        s->end -= keep;
    }
    room = s->size - s->end;
    got =
        s->source->read(s->source, s->buffer + s->end, room > READ_MAX ? READ_MAX : (uint32_t)room);
    if (got < 0 || (uint32_t)got > room) {
        (void)fail_at(s, 0, 0);
        append_text(s, "read error");
        if (s->source->error != NULL) {
            append_text(s, ": ");
            append_text(s, s->source->error);
        }
        return SESSION_ERROR;
    }
    if (got == 0) {
        s->eof = true;
        return SESSION_OK;
    }
    /* One pass over what was read, while it is in the cache, so that the lines need the
     * search only in an input that has a NUL at all. */
    if (!s->nul_read && memchr(s->buffer + s->end, '\0', (size_t)got) != NULL) {
        s->nul_read = true;
    }
    s->end += (size_t)got;
    return SESSION_OK;
}

/* Takes the next line: whole, with its rules applied, or (a line longer than the buffer)
 * as much of it as the buffer holds. SESSION_END when the input has no more. */
static session_status_t load_line(session_stream_t *s)
{
    s->line_start = s->start;
    s->scanned = s->start;
    s->line_dropped = 0;
    s->nul_at = 0;
    s->whole = false;
    s->checked = false;
    s->unterminated = false;
    for (;;) {
        session_status_t status;
        scan_line(s);
        if (s->whole) {
            if (s->unterminated && s->end == s->line_start) {
                return SESSION_END;
            }
            s->line++;
            return check_line(s);
        }
        if (too_long(s)) {
            s->line++;
            return long_line(s);
        }
        if (s->line_start == 0 && s->end == s->size) {
            s->line++; /* in pieces: a buffer smaller than SESSION_LINE_BUFFER */
            return SESSION_OK;
        }
        status = read_more(s, s->line_start);
        if (status != SESSION_OK) {
            return status;
        }
    }
}

/* More of a line in pieces, the bytes before start dropped to make room. */
static session_status_t more(session_stream_t *s)
{
    session_status_t status = read_more(s, s->start);
    if (status != SESSION_OK) {
        return status;
    }
    scan_line(s);
    return !s->whole && too_long(s) ? long_line(s) : SESSION_OK;
}

/* Past the current line, read to its end: its rules first, if it came in pieces. */
static session_status_t end_line(session_stream_t *s)
{
    s->start = s->next;
    return s->checked ? SESSION_OK : check_line(s);
}

/* Reads the current line to its end and past it, counting the commas from start. An error
 * found inside a line is reported after this: its rules come first. */
static session_status_t finish_line(session_stream_t *s, size_t *commas)
{
    size_t count = 0;
    for (;;) {
        size_t limit = text_limit(s);
        count += count_commas(s->buffer + s->start, limit - s->start);
        s->start = limit;
        if (s->whole) {
            break;
        }
        if (more(s) != SESSION_OK) {
            return SESSION_ERROR;
        }
    }
    *commas = count;
    return end_line(s);
}

static session_status_t skip_blanks(session_stream_t *s)
{
    for (;;) {
        size_t limit = text_limit(s);
        while (s->start < limit && is_blank(s->buffer[s->start])) {
            s->start++;
        }
        if (s->start < limit || s->whole) {
            return SESSION_OK;
        }
        if (more(s) != SESSION_OK) {
            return SESSION_ERROR;
        }
    }
}

/* Steps over the field at start, to its comma or the line's end. */
static session_status_t skip_field(session_stream_t *s)
{
    for (;;) {
        size_t limit = text_limit(s);
        const char *comma = memchr(s->buffer + s->start, ',', limit - s->start);
        if (comma != NULL || s->whole) {
            s->start = comma != NULL ? (size_t)(comma - s->buffer) : limit;
            return SESSION_OK;
        }
        s->start = limit;
        if (more(s) != SESSION_OK) {
            return SESSION_ERROR;
        }
    }
}

/* Where the field at start ends (its comma, or the line's end), with the whole field held:
 * *fits is false if it cannot be, the buffer being full from start on. */
static session_status_t field_end(session_stream_t *s, size_t *end, bool *fits)
{
    *fits = true;
    for (;;) {
        size_t limit = text_limit(s);
        const char *comma = memchr(s->buffer + s->start, ',', limit - s->start);
        if (comma != NULL || s->whole) {
            *end = comma != NULL ? (size_t)(comma - s->buffer) : limit;
            return SESSION_OK;
        }
        if (s->start == 0 && s->end == s->size) {
            *fits = false;
            return SESSION_OK;
        }
        if (more(s) != SESSION_OK) {
            return SESSION_ERROR;
        }
    }
}

static bool at_line_end(const session_stream_t *s)
{
    return s->whole && s->start == s->stop;
}

/* ---------------------------------------------------------------------------------------
 * Header */

static unsigned find_slot(session_mode_t mode, const char *name, size_t length)
{
    unsigned slot;
    for (slot = 0; slot < SESSION_SLOT_COUNT; slot++) {
        if (slot_wanted(mode, slot) && strlen(column_names[slot]) == length &&
            memcmp(column_names[slot], name, length) == 0) {
            return slot;
        }
    }
    return SLOT_NONE;
}

/* 1-based number of the first of the header's `count` names from `first` on that equals
 * name, 0 if none. Quadratic, once per file, over ~60 names: cheaper than anything cleverer,
 * and it needs no memory, the whole header being held (SESSION_LINE_BUFFER). */
static uint32_t earlier_name(const session_stream_t *s, size_t first, uint32_t count,
                             const char *name, size_t length)
{
    const char *p = s->buffer + first;
    const char *const end = s->buffer + s->stop;
    uint32_t j;
    for (j = 0; j < count; j++) {
        const char *comma = memchr(p, ',', (size_t)(end - p));
        const char *b = p;
        const char *e = comma != NULL ? comma : end;
        while (b < e && is_blank(*b)) {
            b++;
        }
        while (e > b && is_blank(e[-1])) {
            e--;
        }
        if ((size_t)(e - b) == length && memcmp(b, name, length) == 0) {
            return j + 1u;
        }
        if (comma == NULL) {
            break;
        }
        p = comma + 1;
    }
    return 0;
}

typedef enum {
    NAME_EMPTY,
    NAME_QUOTED,
    NAME_DUPLICATE,
    NAME_TOO_MANY
} name_problem_t;

/* A header error at the 0-based `field` (start at its first byte): too many columns is
 * reported before any name's problem, so the line is counted to its end first. */
static session_status_t header_error(session_stream_t *s, uint32_t field, name_problem_t problem,
                                     const char *quoted, uint32_t earlier)
{
    size_t commas = 0;
    size_t fields;
    unsigned long line = s->line;

    if (finish_line(s, &commas) != SESSION_OK) {
        return SESSION_ERROR;
    }
    fields = field + commas + 1u;
    if (fields > SESSION_MAX_COLUMNS || problem == NAME_TOO_MANY) {
        (void)fail_at(s, line, 0);
        append_unsigned(s, fields);
        append_text(s, " columns, at most ");
        append_unsigned(s, SESSION_MAX_COLUMNS);
        append_text(s, " are supported");
        return SESSION_ERROR;
    }
    (void)fail_at(s, line, (long)field + 1);
    if (problem == NAME_DUPLICATE) {
        append_text(s, "duplicate column ");
        append_text(s, quoted);
        append_text(s, " (fields ");
        append_unsigned(s, earlier);
        append_text(s, " and ");
        append_unsigned(s, field + 1u);
        append_text(s, ")");
    } else {
        append_text(s, "field ");
        append_unsigned(s, field + 1u);
        append_text(s, problem == NAME_EMPTY ? " has an empty column name"
                                             : ": quoted column names are not supported");
    }
    return SESSION_ERROR;
}

/* One header name at start, trimmed and held: its checks and the column it names. */
static session_status_t header_name(session_stream_t *s, uint32_t field, size_t first, size_t end)
{
    const char *name = s->buffer + s->start;
    size_t length = end - s->start;
    unsigned slot;
    uint32_t earlier = 0;

    while (length > 0 && is_blank(name[length - 1u])) {
        length--;
    }
    if (length == 0) {
        return header_error(s, field, NAME_EMPTY, NULL, 0);
    }
    if (name[0] == '"') {
        return header_error(s, field, NAME_QUOTED, NULL, 0);
    }
    slot = find_slot(s->mode, name, length);
    /* Same rules as the Python reader (scripts/armpose/session.py): a malformed header is
     * rejected even where it only concerns columns that would be ignored, since it means
     * the writer was broken; a header in pieces has only the looked-for names to compare. */
    if (s->size >= SESSION_LINE_BUFFER) {
        earlier = earlier_name(s, first, field, name, length);
    } else if (slot != SLOT_NONE) {
        earlier = s->slot_field[slot];
    }
    if (earlier != 0) {
        char quoted[QUOTED_MAX];
        quote(quoted, name, length, '\'');
        return header_error(s, field, NAME_DUPLICATE, quoted, earlier);
    }
    if (slot != SLOT_NONE) {
        s->slot_field[slot] = field + 1u;
        s->order[s->present++] = (uint8_t)slot;
    }
    s->start = end;
    return SESSION_OK;
}

static session_status_t parse_header(session_stream_t *s)
{
    const size_t first = s->start; /* whole lines only: where the names start */
    uint32_t field = 0;
    unsigned missing = 0;
    unsigned slot;

    for (;;) {
        size_t end = 0;
        bool fits = true;
        if (skip_blanks(s) != SESSION_OK) {
            return SESSION_ERROR;
        }
        if (field == SESSION_MAX_COLUMNS) {
            return header_error(s, field, NAME_TOO_MANY, NULL, 0);
        }
        if (field_end(s, &end, &fits) != SESSION_OK) {
            return SESSION_ERROR;
        }
        if (fits) {
            if (header_name(s, field, first, end) != SESSION_OK) {
                return SESSION_ERROR;
            }
        } else if (s->buffer[s->start] == '"') {
            return header_error(s, field, NAME_QUOTED, NULL, 0);
        } else if (skip_field(s) != SESSION_OK) { /* longer than any name looked for */
            return SESSION_ERROR;
        }
        field++;
        if (at_line_end(s)) {
            break;
        }
        s->start++; /* the comma */
    }
    if (end_line(s) != SESSION_OK) {
        return SESSION_ERROR;
    }
    s->field_count = field;

    for (slot = 0; slot < SESSION_SLOT_COUNT; slot++) {
        if (slot_required(s->mode, slot) && s->slot_field[slot] == 0) {
            missing++;
        }
    }
    if (missing > 0) {
        (void)fail_at(s, s->line, 0);
        append_text(s, missing > 1 ? "missing columns " : "missing column ");
        for (slot = 0, missing = 0; slot < SESSION_SLOT_COUNT; slot++) {
            if (slot_required(s->mode, slot) && s->slot_field[slot] == 0) {
                append_text(s, missing++ > 0 ? ", '" : "'");
                append_text(s, column_names[slot]);
                append_text(s, "'");
            }
        }
        return SESSION_ERROR;
    }
    s->opened = true;
    return SESSION_OK;
}

session_status_t session_stream_open(session_stream_t *s, session_source_t *source,
                                     const session_stream_config_t *config, const char *name,
                                     session_mode_t mode)
{
    memset(s, 0, sizeof *s);
    s->source = source;
    s->name = name != NULL ? name : "session";
    s->mode = mode;
    if (source == NULL || source->read == NULL) {
        return fail(s, 0, "no file");
    }
    if (config == NULL || config->buffer == NULL) {
        return fail(s, 0, "out of memory");
    }
    if (config->size < SESSION_MIN_BUFFER) {
        return fail(s, 0, "session buffer too small");
    }
    s->buffer = config->buffer;
    s->size = config->size;
    s->format_time = config->format_time;

    for (;;) {
        size_t commas;
        session_status_t status = load_line(s);
        if (status == SESSION_END) {
            return fail(s, 0,
                        s->line == 0 ? "empty file: no header row"
                                     : "no header row (only comments or blank lines)");
        }
        if (status != SESSION_OK) {
            return status;
        }
        /* An editor's byte order mark: harmless, but it would end up in the first name. */
        if (s->line == 1 && text_limit(s) - s->start >= 3 &&
            memcmp(s->buffer + s->start, "\xef\xbb\xbf", 3) == 0) {
            s->start += 3;
        }
        if (skip_blanks(s) != SESSION_OK) {
            return SESSION_ERROR;
        }
        if (!at_line_end(s) && s->buffer[s->start] != '#') {
            return parse_header(s);
        }
        if (finish_line(s, &commas) != SESSION_OK) { /* a comment or a blank line */
            return SESSION_ERROR;
        }
    }
}

/* ---------------------------------------------------------------------------------------
 * Rows */

static session_status_t field_count_error(session_stream_t *s, unsigned long line, size_t fields)
{
    (void)fail_at(s, line, 0);
    append_unsigned(s, fields);
    append_text(s, fields == 1 ? " field, the header has " : " fields, the header has ");
    append_unsigned(s, s->field_count);
    if (s->unterminated && fields < s->field_count) {
        append_text(s, " (truncated file?)");
    }
    return SESSION_ERROR;
}

/* Counts the fields from the 0-based `field`, at start, to the line's end. */
static session_status_t count_fields(session_stream_t *s, uint32_t field, size_t *fields)
{
    size_t commas = 0;
    if (finish_line(s, &commas) != SESSION_OK) {
        return SESSION_ERROR;
    }
    *fields = field + commas + 1u;
    return SESSION_OK;
}

/* A field that is not a value of its column (start at its first byte). problem: what is
 * wrong, NULL for "not a number" (or "empty value"). */
static session_status_t bad_value(session_stream_t *s, uint32_t field, unsigned slot,
                                  const char *text, size_t length, const char *problem)
{
    char quoted[QUOTED_MAX];
    size_t fields = 0;
    unsigned long line = s->line;

    quote(quoted, text, length, '"'); /* before the rest of the line may push it out */
    if (count_fields(s, field, &fields) != SESSION_OK) {
        return SESSION_ERROR;
    }
    /* A wrong field count explains a bad value better than the value itself. */
    if (fields != s->field_count) {
        return field_count_error(s, line, fields);
    }
    (void)fail_at(s, line, (long)field + 1);
    append_text(s, "column '");
    append_text(s, column_names[slot]);
    append_text(s, "': ");
    append_text(s, problem != NULL ? problem : length == 0 ? "empty value" : "not a number");
    append_text(s, ": ");
    append_text(s, quoted);
    return SESSION_ERROR;
}

/* The value of the field at text (its blanks skipped), which ends before end: where the
 * conversion stopped, past the blanks after it. NULL after reporting a bad value. */
static const char *take_value(session_stream_t *s, uint32_t field, unsigned slot, const char *text,
                              const char *end, session_values_t *row)
{
    double value = 0.0;
    size_t taken = number_text_scan_double(text, (size_t)(end - text), &value);
    const char *stop = text + taken;

    while (stop < end && is_blank(*stop)) {
        stop++;
    }
    s->start = (size_t)(text - s->buffer);
    if (taken == 0 || (stop < end && *stop != ',')) {
        /* Not a number, or more than one thing in the field: quote it trimmed. */
        const char *comma = memchr(text, ',', (size_t)(end - text));
        const char *text_end = comma != NULL ? comma : end;
        while (text_end > text && is_blank(text_end[-1])) {
            text_end--;
        }
        (void)bad_value(s, field, slot, text, (size_t)(text_end - text), NULL);
        return NULL;
    }
    if (s->mode == SESSION_MODE_ADC && slot >= SESSION_SLOT_ADC_FIRST) {
        uint32_t count;
        if (!replay_frame_count(text, taken, &count)) {
            (void)bad_value(s, field, slot, text, taken,
                            "not a count (0..4294967295, digits only)");
            return NULL;
        }
        row->adc[slot - SESSION_SLOT_ADC_FIRST] = count;
    } else if (slot == SESSION_COL_T) {
        size_t kept = taken < SESSION_TIME_TEXT - 1u ? taken : SESSION_TIME_TEXT - 1u;
        memcpy(s->t_text, text, kept);
        s->t_text[kept] = '\0';
    }
    row->value[slot] = value;
    return stop;
}

/* A line in pieces: the field at start, its blanks skipped, held up to its separator. */
static session_status_t hold_field(session_stream_t *s, uint32_t field, unsigned slot)
{
    size_t end = 0;
    bool fits = true;
    if (skip_blanks(s) != SESSION_OK || field_end(s, &end, &fits) != SESSION_OK) {
        return SESSION_ERROR;
    }
    return fits ? SESSION_OK
                : bad_value(s, field, slot, s->buffer + s->start, s->end - s->start,
                            "field too long");
}

/* The time rules of a row whose fields are all read. */
static session_status_t check_time(session_stream_t *s, session_values_t *row)
{
    const double t = row->value[SESSION_COL_T];
    const long column = (long)s->slot_field[SESSION_COL_T];

    if (!isfinite(t)) {
        (void)fail_at(s, s->line, column);
        append_text(s, "column 't': time must be finite, got ");
        append_text(s, non_finite_text(t));
        return SESSION_ERROR;
    }
    if (s->have_previous_t && !(t > s->previous_t)) {
        char now[SESSION_TIME_TEXT];
        char before[SESSION_TIME_TEXT];
        if (s->format_time != NULL) {
            s->format_time(now, t);
            s->format_time(before, s->previous_t);
        } else {
            memcpy(now, s->t_text, sizeof now);
            memcpy(before, s->previous_t_text, sizeof before);
        }
        (void)fail_at(s, s->line, column);
        append_text(s, "t=");
        append_text(s, now);
        append_text(s, " does not increase (previous ");
        append_text(s, before);
        append_text(s, ")");
        return SESSION_ERROR;
    }
    if (s->mode == SESSION_MODE_ADC && !replay_frame_time_us(t, &row->time_us)) {
        size_t length = strlen(s->t_text);
        (void)fail_at(s, s->line, column);
        append_text(s, "column 't': ADC mode needs 0 <= t < 2^53 us, got ");
        append(s, s->t_text, length < QUOTE_MAX ? length : QUOTE_MAX);
        return SESSION_ERROR;
    }
    s->have_previous_t = true;
    s->previous_t = t;
    if (s->format_time == NULL) {
        memcpy(s->previous_t_text, s->t_text, sizeof s->previous_t_text);
    }
    return SESSION_OK;
}

/* One pass over the fields with the position in locals: the host's rows are always whole,
 * and its speed is made here. A required field is converted where it starts and the
 * conversion's stop is the field's end, so only the ignored fields need a search for the
 * comma. A line in pieces takes the slow branches, which read on and come back with the
 * position where the buffer now holds it. */
static session_status_t parse_row(session_stream_t *s, session_values_t *row)
{
    const unsigned long line = s->line;
    const char *const base = s->buffer;
    const char *p = base + s->start;
    const char *end = base + text_limit(s);
    uint32_t field = 0;
    unsigned next = 0; /* into order[]: the next column to convert */
    size_t fields = 0;

    memset(row, 0, sizeof *row);
    for (;;) {
        if (field >= s->field_count || next == s->present) {
            /* Too many fields, or only ignored ones left: they need counting, not
             * splitting. */
            s->start = (size_t)(p - base);
            if (count_fields(s, field, &fields) != SESSION_OK) {
                return SESSION_ERROR;
            }
            if (field >= s->field_count) {
                return field_count_error(s, line, fields);
            }
            break;
        }
        if (s->slot_field[s->order[next]] == field + 1u) {
            unsigned slot = s->order[next++];
            while (p < end && is_blank(*p)) {
                p++;
            }
            if (!s->whole) {
                s->start = (size_t)(p - base);
                if (hold_field(s, field, slot) != SESSION_OK) {
                    return SESSION_ERROR;
                }
                p = base + s->start;
                end = base + text_limit(s);
            }
            p = take_value(s, field, slot, p, end, row);
            if (p == NULL) {
                return SESSION_ERROR;
            }
        } else {
            const char *comma = memchr(p, ',', (size_t)(end - p));
            if (comma != NULL || s->whole) {
                p = comma != NULL ? comma : end;
            } else {
                s->start = (size_t)(end - base);
                if (skip_field(s) != SESSION_OK) {
                    return SESSION_ERROR;
                }
                p = base + s->start;
                end = base + text_limit(s);
            }
        }
        field++;
        if (p == end && s->whole) {
            s->start = (size_t)(p - base);
            if (end_line(s) != SESSION_OK) {
                return SESSION_ERROR;
            }
            fields = field;
            break;
        }
        p++; /* the comma; an empty last field follows a final one */
    }
    if (fields != s->field_count) {
        return field_count_error(s, line, fields);
    }
    return check_time(s, row);
}

session_status_t session_stream_next(session_stream_t *s, session_values_t *values)
{
    if (s->failed) {
        return SESSION_ERROR;
    }
    if (!s->opened) {
        return fail(s, 0, "reader used without a successful open");
    }
    for (;;) {
        size_t commas;
        session_status_t status = load_line(s);
        if (status != SESSION_OK) {
            return status;
        }
        if (skip_blanks(s) != SESSION_OK) {
            return SESSION_ERROR;
        }
        if (at_line_end(s)) {
            if (s->pending_blank_line == 0) {
                s->pending_blank_line = s->line;
            }
            if (end_line(s) != SESSION_OK) {
                return SESSION_ERROR;
            }
            continue;
        }
        if (s->pending_blank_line != 0 || s->buffer[s->start] == '#') {
            unsigned long line = s->line;
            if (finish_line(s, &commas) != SESSION_OK) {
                return SESSION_ERROR;
            }
            if (s->pending_blank_line == 0) {
                return fail(s, line, "comment lines are only allowed before the header");
            }
            (void)fail_at(s, s->pending_blank_line, 0);
            append_text(s, "blank line inside the data (more rows follow at line ");
            append_unsigned(s, line);
            append_text(s, ")");
            return SESSION_ERROR;
        }
        return parse_row(s, values);
    }
}
