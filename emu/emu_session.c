/* Session CSV reader for the emulated target: see emu_session.h.
 *
 * A character stream over one small chunk buffer, taken apart one field at a time: a field
 * is copied (trimmed, at most EMU_SESSION_FIELD_MAX - 1 characters) only so that a number
 * can be converted or a name compared; nothing else of a line is kept, so a line may be
 * arbitrarily long. */
#include "emu_session.h"

#include <math.h>
#include <string.h>

#include "number_text.h"
#include "replay_frame.h"

#define END_OF_INPUT (-1)
#define QUOTE_MAX 40u

static const char *const column_names[EMU_COL_COUNT] = {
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

const char *emu_session_column_name(emu_column_t column)
{
    return (unsigned)column < EMU_COL_COUNT ? column_names[column] : "?";
}

bool emu_session_has(const emu_session_t *session, emu_column_t column)
{
    return (unsigned)column < EMU_COL_COUNT && session->column_present[column];
}

static bool is_adc_column(unsigned column)
{
    return column >= EMU_COL_ADC_FIRST && column < EMU_COL_COUNT;
}

/* ADC mode leaves the SI sensor columns alone, as the host's reader does. */
static bool looked_for(const emu_session_t *s, unsigned column)
{
    return s->mode == EMU_SESSION_MODE_SI ||
           !(column >= EMU_COL_GYRO_X && column <= EMU_COL_ACC_B_Z);
}

static bool required(const emu_session_t *s, unsigned column)
{
    if (s->mode == EMU_SESSION_MODE_SI) {
        return column < EMU_COL_REQUIRED_COUNT;
    }
    return looked_for(s, column);
}

/* ---------------------------------------------------------------------------------------
 * Messages */

static void append(emu_session_t *s, const char *text, size_t length)
{
    size_t used = strlen(s->message);
    size_t room = sizeof s->message - 1 - used;
    if (length > room) {
        length = room;
    }
    memcpy(s->message + used, text, length);
    s->message[used + length] = '\0';
}

static void append_text(emu_session_t *s, const char *text)
{
    append(s, text, strlen(text));
}

static void append_unsigned(emu_session_t *s, uint32_t value)
{
    char digits[NUMBER_TEXT_UNSIGNED_MAX];
    append(s, digits, number_text_format_unsigned(digits, value));
}

/* A field as the host quotes it: bounded, control and non-ASCII bytes escaped. */
static void append_quoted(emu_session_t *s, const char *text, size_t length, bool truncated)
{
    static const char hex[] = "0123456789abcdef";
    size_t i;
    append_text(s, "\"");
    for (i = 0; i < length && i < QUOTE_MAX; i++) {
        unsigned char c = (unsigned char)text[i];
        char escaped[4];
        if (c == '"' || c == '\\') {
            escaped[0] = '\\';
            escaped[1] = (char)c;
            append(s, escaped, 2);
        } else if (c < 0x20 || c >= 0x7f) {
            escaped[0] = '\\';
            escaped[1] = 'x';
            escaped[2] = hex[c >> 4];
            escaped[3] = hex[c & 0xfu];
            append(s, escaped, 4);
        } else {
            escaped[0] = (char)c;
            append(s, escaped, 1);
        }
    }
    append_text(s, "\"");
    if (truncated || length > QUOTE_MAX) {
        append_text(s, "...");
    }
}

/* Starts the message "NAME:LINE: " (line 0: "NAME: "); the caller appends the rest. */
static emu_session_status_t fail_at(emu_session_t *s, uint32_t line)
{
    s->failed = true;
    s->error_line = line;
    s->message[0] = '\0';
    append_text(s, s->name);
    append_text(s, ":");
    if (line > 0) {
        append_unsigned(s, line);
        append_text(s, ":");
    }
    append_text(s, " ");
    return EMU_SESSION_ERROR;
}

static emu_session_status_t fail_read(emu_session_t *s)
{
    (void)fail_at(s, s->line);
    append_text(s, "read error");
    return EMU_SESSION_ERROR;
}

/* ---------------------------------------------------------------------------------------
 * Characters and fields */

static int peek_char(emu_session_t *s)
{
    if (s->position == s->length) {
        int32_t got;
        if (s->at_end) {
            return END_OF_INPUT;
        }
        got = s->read(s->context, s->chunk, EMU_SESSION_CHUNK);
        if (got <= 0 || (uint32_t)got > EMU_SESSION_CHUNK) {
            s->at_end = true;
            s->read_failed = got != 0;
            return END_OF_INPUT;
        }
        s->position = 0;
        s->length = (uint32_t)got;
    }
    return (unsigned char)s->chunk[s->position];
}

static int next_char(emu_session_t *s)
{
    int c = peek_char(s);
    if (c != END_OF_INPUT) {
        s->position++;
    }
    return c;
}

static bool is_blank(int c)
{
    return c == ' ' || c == '\t';
}

typedef struct {
    char text[EMU_SESSION_FIELD_MAX];
    size_t length;                /* stored, trimmed */
    bool truncated;               /* longer than the buffer */
    size_t raw;                   /* characters consumed, separator excluded */
    int terminator;               /* ',', '\n' or END_OF_INPUT */
} field_t;

/* One field up to and including its separator. Leading spaces and tabs are skipped, and
 * trailing ones dropped, with a CR before the line feed. */
static void read_field(emu_session_t *s, field_t *f)
{
    size_t trimmed = 0;           /* stored length without trailing blanks */
    f->length = 0;
    f->truncated = false;
    f->raw = 0;
    for (;;) {
        int c = next_char(s);
        if (c == END_OF_INPUT || c == ',' || c == '\n') {
            f->terminator = c;
            break;
        }
        f->raw++;
        if (f->length == 0 && !f->truncated && is_blank(c)) {
            continue;
        }
        if (f->length < sizeof f->text - 1) {
            f->text[f->length++] = (char)c;
            if (!is_blank(c) && c != '\r') {
                trimmed = f->length;
            }
        } else if (!is_blank(c) && c != '\r') {
            /* Content beyond the buffer; blanks there are only trailing ones so far. */
            f->truncated = true;
        }
    }
    if (f->truncated) {
        trimmed = f->length;
    } else if (f->terminator == ',' && trimmed < f->length) {
        /* A CR that is not at the end of the line is content: keep it so it is refused. */
        size_t i;
        for (i = trimmed; i < f->length; i++) {
            if (f->text[i] == '\r') {
                trimmed = i + 1;
            }
        }
    }
    f->length = trimmed;
    f->text[f->length] = '\0';
}

static void skip_line(emu_session_t *s)
{
    int c;
    do {
        c = next_char(s);
    } while (c != '\n' && c != END_OF_INPUT);
}

/* ---------------------------------------------------------------------------------------
 * Header */

emu_session_status_t emu_session_open(emu_session_t *s, const char *name,
                                      emu_session_mode_t mode, emu_read_fn read, void *context)
{
    field_t field;
    uint32_t header_line;
    unsigned missing = 0;
    bool seen_any = false;
    unsigned i;

    memset(s, 0, sizeof *s);
    s->name = name;
    s->mode = mode;
    s->read = read;
    s->context = context;
    s->line = 1;

    /* UTF-8 byte order mark. */
    if (peek_char(s) == 0xEF) {
        (void)next_char(s);
        if (next_char(s) != 0xBB || next_char(s) != 0xBF) {
            (void)fail_at(s, 1);
            append_text(s, "not a UTF-8 text file");
            return EMU_SESSION_ERROR;
        }
    }
    /* Comments and blank lines. */
    for (;;) {
        int c = peek_char(s);
        seen_any = seen_any || c != END_OF_INPUT;
        while (is_blank(c) || c == '\r') {
            (void)next_char(s);
            c = peek_char(s);
        }
        if (c == '#') {
            skip_line(s);
            s->line++;
        } else if (c == '\n') {
            (void)next_char(s);
            s->line++;
        } else if (c == END_OF_INPUT) {
            if (s->read_failed) {
                return fail_read(s);
            }
            (void)fail_at(s, 0);
            append_text(s, s->line == 1 && !seen_any ? "empty file: no header row"
                                                     : "no header row (only comments or blank lines)");
            return EMU_SESSION_ERROR;
        } else {
            break;
        }
    }

    header_line = s->line;
    do {
        read_field(s, &field);
        s->field_count++;
        if (field.length == 0) {
            (void)fail_at(s, header_line);
            append_text(s, "column ");
            append_unsigned(s, s->field_count);
            append_text(s, " has an empty name");
            return EMU_SESSION_ERROR;
        }
        if (field.truncated) {
            continue;             /* longer than any name looked for */
        }
        for (i = 0; i < EMU_COL_COUNT; i++) {
            if (looked_for(s, i) && strcmp(field.text, column_names[i]) == 0) {
                if (s->column_present[i]) {
                    (void)fail_at(s, header_line);
                    append_text(s, "duplicate column '");
                    append_text(s, column_names[i]);
                    append_text(s, "' (fields ");
                    append_unsigned(s, s->column_field[i] + 1);
                    append_text(s, " and ");
                    append_unsigned(s, s->field_count);
                    append_text(s, ")");
                    return EMU_SESSION_ERROR;
                }
                s->column_present[i] = true;
                s->column_field[i] = s->field_count - 1;
                s->order[s->present_count++] = (uint8_t)i;
                break;
            }
        }
    } while (field.terminator == ',');
    if (s->read_failed) {
        return fail_read(s);
    }
    s->line++;

    for (i = 0; i < EMU_COL_COUNT; i++) {
        missing += required(s, i) && !s->column_present[i];
    }
    if (missing == 0) {
        return EMU_SESSION_OK;
    }
    (void)fail_at(s, header_line);
    append_text(s, missing > 1 ? "missing columns " : "missing column ");
    for (i = 0, missing = 0; i < EMU_COL_COUNT; i++) {
        if (required(s, i) && !s->column_present[i]) {
            append_text(s, missing++ > 0 ? ", '" : "'");
            append_text(s, column_names[i]);
            append_text(s, "'");
        }
    }
    return EMU_SESSION_ERROR;
}

/* ---------------------------------------------------------------------------------------
 * Rows */

static emu_session_status_t field_count_error(emu_session_t *s, uint32_t line, uint32_t fields,
                                              bool at_end)
{
    (void)fail_at(s, line);
    append_unsigned(s, fields);
    append_text(s, fields == 1 ? " field, the header has " : " fields, the header has ");
    append_unsigned(s, s->field_count);
    if (at_end && fields < s->field_count) {
        append_text(s, " (truncated file?)");
    }
    return EMU_SESSION_ERROR;
}

/* Steps over the rest of a line whose fields are being counted; returns the total. */
static uint32_t count_rest(emu_session_t *s, uint32_t fields, int terminator)
{
    while (terminator == ',') {
        int c = next_char(s);
        if (c == ',') {
            fields++;
        } else if (c == '\n' || c == END_OF_INPUT) {
            fields++;
            terminator = c;
        }
    }
    return fields;
}

emu_session_status_t emu_session_next(emu_session_t *s, emu_row_t *row)
{
    field_t field;
    uint32_t line;
    uint32_t index = 0;           /* field number, 0-based */
    unsigned next_present = 0;    /* into order[] */
    char t_text[EMU_SESSION_FIELD_MAX];

    if (s->failed) {
        return EMU_SESSION_ERROR;
    }
    memset(row, 0, sizeof *row);
    t_text[0] = '\0';
    for (;;) {
        line = s->line;
        read_field(s, &field);
        if (field.terminator == END_OF_INPUT && field.raw == 0) {
            return s->read_failed ? fail_read(s) : EMU_SESSION_END;
        }
        if (field.length == 0 && field.terminator != ',') {
            /* A blank line: fine at the end of the file, an error before more data. */
            if (s->blank_line == 0) {
                s->blank_line = line;
            }
            s->line++;
            if (field.terminator == END_OF_INPUT) {
                return s->read_failed ? fail_read(s) : EMU_SESSION_END;
            }
            continue;
        }
        break;
    }
    if (s->blank_line != 0) {
        (void)fail_at(s, s->blank_line);
        append_text(s, "blank line inside the data (more rows follow at line ");
        append_unsigned(s, line);
        append_text(s, ")");
        return EMU_SESSION_ERROR;
    }
    if (field.length > 0 && field.text[0] == '#') {
        (void)fail_at(s, line);
        append_text(s, "comment lines are only allowed before the header");
        return EMU_SESSION_ERROR;
    }

    for (;;) {
        if (index >= s->field_count) {
            uint32_t fields = count_rest(s, index + 1, field.terminator);
            s->line++;
            return field_count_error(s, line, fields, false);
        }
        if (next_present < s->present_count &&
            s->column_field[s->order[next_present]] == index) {
            unsigned column = s->order[next_present++];
            const char *problem = NULL;
            if (field.truncated ||
                !number_text_parse_double(field.text, field.length, &row->value[column])) {
                problem = field.length == 0 ? "empty value: "
                          : field.truncated ? "field too long: "
                                            : "not a number: ";
            } else if (s->mode == EMU_SESSION_MODE_ADC && is_adc_column(column) &&
                       !replay_frame_count(field.text, field.length,
                                           &row->adc[column - EMU_COL_ADC_FIRST])) {
                problem = "not a count (0..4294967295, digits only): ";
            }
            if (problem != NULL) {
                /* A wrong field count explains a bad value better than the value. */
                uint32_t fields = count_rest(s, index + 1, field.terminator);
                bool at_end = peek_char(s) == END_OF_INPUT;
                s->line++;
                if (fields != s->field_count) {
                    return field_count_error(s, line, fields, at_end);
                }
                (void)fail_at(s, line);
                append_text(s, "column '");
                append_text(s, column_names[column]);
                append_text(s, "': ");
                append_text(s, problem);
                append_quoted(s, field.text, field.length, field.truncated);
                return EMU_SESSION_ERROR;
            }
            if (column == EMU_COL_T) {
                memcpy(t_text, field.text, field.length + 1);
            }
        }
        index++;
        if (field.terminator != ',') {
            break;
        }
        read_field(s, &field);
    }
    s->line++;
    if (index != s->field_count) {
        return field_count_error(s, line, index, field.terminator == END_OF_INPUT);
    }

    if (!isfinite(row->value[EMU_COL_T])) {
        (void)fail_at(s, line);
        append_text(s, "column 't': time must be finite, got ");
        append_text(s, t_text);
        return EMU_SESSION_ERROR;
    }
    if (s->have_previous_t && !(row->value[EMU_COL_T] > s->previous_t)) {
        (void)fail_at(s, line);
        append_text(s, "t=");
        append_text(s, t_text);
        append_text(s, " does not increase (previous ");
        append_text(s, s->previous_t_text);
        append_text(s, ")");
        return EMU_SESSION_ERROR;
    }
    if (s->mode == EMU_SESSION_MODE_ADC &&
        !replay_frame_time_us(row->value[EMU_COL_T], &row->time_us)) {
        (void)fail_at(s, line);
        append_text(s, "column 't': ADC mode needs 0 <= t < 2^53 us, got ");
        append(s, t_text, strlen(t_text) < QUOTE_MAX ? strlen(t_text) : QUOTE_MAX);
        return EMU_SESSION_ERROR;
    }
    s->have_previous_t = true;
    s->previous_t = row->value[EMU_COL_T];
    memcpy(s->previous_t_text, t_text, sizeof t_text);
    return EMU_SESSION_OK;
}
