/* The shared session reader (replay/session_stream.h) in the targets' configuration, a
 * buffer smaller than a line, on the host: every text gives the same rows and the same error
 * as with a buffer that holds its lines whole, whatever the buffer's size and however the
 * source cuts its reads; then the differences the header documents (a field too long to
 * hold, duplicates among ignored names, t as written), the SI mode with the optional count
 * columns, and the source's read error and stream end. The format's rules themselves are
 * tests/test_session_reader.c's, through the host's adapter. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "session_stream.h"
#include "session_text.h"
#include "test_support.h"

#define ADC_COUNTS "1,2,3,4,5,6,7,8,9,10,11,12,13,14"

/* ---------------------------------------------------------------------------------------
 * A text as the source, read at most `chunk` bytes at a time */

typedef struct {
    const char *text;
    size_t length;
    size_t at;
    size_t chunk;
    bool fail; /* a read error once the text is read */
} text_source_t;

static int32_t read_text(session_source_t *source, char *buffer, uint32_t size)
{
    text_source_t *t = source->context;
    size_t n = t->length - t->at;
    if (n == 0 && t->fail) {
        source->error = "boom";
        return -1;
    }
    n = n < size ? n : size;
    n = n < t->chunk ? n : t->chunk;
    memcpy(buffer, t->text + t->at, n);
    t->at += n;
    return (int32_t)n;
}

typedef struct {
    text_source_t text;
    session_source_t source;
    session_stream_t stream;
    char *buffer;
} reader_t;

static session_status_t open_reader(reader_t *r, const char *text, size_t length, size_t size,
                                    size_t chunk, session_mode_t mode)
{
    session_stream_config_t config;
    r->text = (text_source_t){text, length, 0, chunk, false};
    r->source = (session_source_t){read_text, &r->text, false, NULL};
    r->buffer = malloc(size);
    assert_non_null(r->buffer);
    config = (session_stream_config_t){r->buffer, size, NULL};
    return session_stream_open(&r->stream, &r->source, &config, "s.csv", mode);
}

/* Everything the reader gives for a text: each row's values and the last status with its
 * error, as text to compare. */
static char *transcript(const char *text, size_t length, size_t size, size_t chunk,
                        session_mode_t mode)
{
    size_t capacity = 1u << 20;
    char *out = malloc(capacity);
    size_t used = 0;
    reader_t r;
    session_values_t row;
    session_status_t status = open_reader(&r, text, length, size, chunk, mode);
    assert_non_null(out);
    while (status == SESSION_OK && (status = session_stream_next(&r.stream, &row)) == SESSION_OK) {
        unsigned i;
        used += (size_t)snprintf(out + used, capacity - used, "line %lu:", r.stream.line);
        for (i = 0; i < SESSION_SLOT_COUNT; i++) {
            used += (size_t)snprintf(out + used, capacity - used, " %a", row.value[i]);
        }
        for (i = 0; i < SESSION_ADC_COLUMNS; i++) {
            used += (size_t)snprintf(out + used, capacity - used, " %u", (unsigned)row.adc[i]);
        }
        used += (size_t)snprintf(out + used, capacity - used, " %llu\n",
                                 (unsigned long long)row.time_us);
        assert_true(used < capacity - 1024u);
    }
    (void)snprintf(out + used, capacity - used, "status %d, %lu:%ld %s\n", (int)status,
                   r.stream.error.line, r.stream.error.column,
                   status == SESSION_ERROR ? r.stream.error.message : "");
    free(r.buffer);
    return out;
}

/* ---------------------------------------------------------------------------------------
 * In pieces as whole */

/* Texts whose lines are longer than the small buffers, with their CRs, blanks, NULs and
 * fields at every offset to a piece's end. */
static char *build_text(int which, size_t *length)
{
    size_t capacity = 200000;
    char *text = malloc(capacity);
    char pad[1200];
    int n = 0;
    assert_non_null(text);
    memset(pad, 'n', sizeof pad - 1);
    pad[sizeof pad - 1] = '\0';
    switch (which) {
        case 0: /* a long ignored column first, CRLF, a long comment */
            n = snprintf(text, capacity,
                         "\xef\xbb\xbf# %.700s\r\n\r\n   \t \r\nnote," HEADER "\r\n"
                         "%.900s," ROW_AT("0") "\r\n%.300s," ROW_AT(
                             "0.001") "\r\n"
                                      "x," ROW_AT("0.002") "\r\n\r\n  \r\n",
                         pad, pad, pad);
            break;
        case 1: /* blanks around values, a long tail, no final newline */
            n = snprintf(
                text, capacity,
                HEADER ",note\n"
                       "  0.25  ,   +1 ,2,3,4,5,6,7,8,9,10,11,12,13,14,15,\t16\t,%.1000s\n" ROW_AT(
                           "0.5") ",%.999s\r\n" ROW_AT("0.75") ",%.600s",
                pad, pad, pad);
            break;
        case 2: /* a NUL far into the ignored tail */
            n = snprintf(text, capacity, HEADER ",note\n" ROW_AT("0") ",%.1000s", pad);
            text[n - 3] = '\0';
            n += snprintf(text + n, capacity - (size_t)n, "\n" ROW_AT("0.001") "\n");
            break;
        case 3: /* a bad value, then a wrong field count, in a long line */
            n = snprintf(text, capacity,
                         "%.400s," HEADER "\n%.400s," ROW_AT("0") "\n%.500s,0,x,0,0\n", pad, pad,
                         pad);
            break;
        case 4: /* ADC mode's columns after a long one */
            n = snprintf(text, capacity,
                         "%.300s," ADC_HEADER "\n%.700s,0.001,0.27,0.01,-0.3,1,0,0,0," ADC_COUNTS
                         "\n"
                         "%.300s,0.002,0.27,0.01,-0.3,1,0,0,0," ADC_COUNTS ",9\n",
                         pad, pad, pad);
            break;
        case 5: /* a blank line of many blanks inside the data */
            n = snprintf(text, capacity, HEADER "\n" ROW_AT("0") "\n%*s\r\n" ROW_AT("1") "\n", 700,
                         "");
            break;
        default: { /* a line beyond SESSION_MAX_LINE */
            size_t i;
            n = snprintf(text, capacity, HEADER ",note\n" ROW_AT("0") ",");
            for (i = 0; i < 70000; i++) {
                text[n++] = 'z';
            }
            n += snprintf(text + n, capacity - (size_t)n, "\n");
            break;
        }
    }
    assert_true(n > 0 && (size_t)n < capacity);
    *length = (size_t)n;
    return text;
}

static void test_pieces_give_what_whole_lines_give(void **state)
{
    static const size_t sizes[] = {SESSION_MIN_BUFFER, 65, 66, 97, 128, 255, 512, 1000};
    static const size_t chunks[] = {1, 7, 1u << 30};
    int which;
    (void)state;
    for (which = 0; which < 7; which++) {
        size_t length;
        char *text = build_text(which, &length);
        session_mode_t mode = which == 4 ? SESSION_MODE_ADC : SESSION_MODE_SI;
        char *whole = transcript(text, length, SESSION_LINE_BUFFER, 1u << 30, mode);
        size_t i;
        size_t j;
        for (i = 0; i < sizeof sizes / sizeof sizes[0]; i++) {
            for (j = 0; j < sizeof chunks / sizeof chunks[0]; j++) {
                char *pieces = transcript(text, length, sizes[i], chunks[j], mode);
                if (strcmp(pieces, whole) != 0) {
                    fail_msg("text %d, buffer %zu, reads of %zu:\n%s\nwhole:\n%s", which, sizes[i],
                             chunks[j], pieces, whole);
                }
                free(pieces);
            }
        }
        free(whole);
        free(text);
    }
}

/* ---------------------------------------------------------------------------------------
 * The documented differences */

static void expect_message(const char *text, size_t size, session_mode_t mode, const char *message)
{
    char *got = transcript(text, strlen(text), size, 1u << 30, mode);
    const char *last = strstr(got, "status ");
    assert_non_null(last);
    assert_string_equal(strchr(last, ' ') + 1, message);
    free(got);
}

static void test_a_converted_field_must_fit_in_the_buffer(void **state)
{
    /* 80 digits: a number, too long for 64 bytes. */
    static const char text[] =
        HEADER "\n0.1,"
               "00000000000000000000000000000000000000000000000000000000000000000000000000000001"
               ",0.2,0.3,1,2,9.81,1.5,2.5,9.5,0.27,0.01,-0.3,1,0,0,0\n";
    (void)state;
    expect_message(text, SESSION_MIN_BUFFER, SESSION_MODE_SI,
                   "2, 2:2 s.csv:2: column 'gyro_x': field too long: "
                   "\"0000000000000000000000000000000000000000\"...\n");
    expect_message(text, 128, SESSION_MODE_SI, "1, 0:0 \n");
}

static void test_duplicates_among_ignored_names_need_the_whole_header(void **state)
{
    (void)state;
    expect_message("x," HEADER ",x\n", SESSION_LINE_BUFFER, SESSION_MODE_SI,
                   "2, 1:19 s.csv:1: duplicate column 'x' (fields 1 and 19)\n");
    expect_message("x," HEADER ",x\n", 512, SESSION_MODE_SI, "1, 0:0 \n");
    /* A looked-for one is found in pieces too. */
    expect_message(HEADER ",gyro_y\n", 512, SESSION_MODE_SI,
                   "2, 1:18 s.csv:1: duplicate column 'gyro_y' (fields 3 and 18)\n");
}

static void test_t_as_written_without_a_formatter(void **state)
{
    (void)state;
    expect_message(HEADER
                   "\n" ROW_AT("0.1") "\n" ROW_AT("0.1000000000000000055511151231257827") "\n",
                   512, SESSION_MODE_SI,
                   "2, 3:1 s.csv:3: t=0.1000000000000000055511151231257827 does not increase "
                   "(previous 0.1)\n");
    /* The non-finite forms are printf's, whatever was written. */
    expect_message(HEADER "\n" ROW_AT("-NaN") "\n", 512, SESSION_MODE_SI,
                   "2, 2:1 s.csv:2: column 't': time must be finite, got -nan\n");
    expect_message(HEADER "\n" ROW_AT("1e999") "\n", 512, SESSION_MODE_SI,
                   "2, 2:1 s.csv:2: column 't': time must be finite, got inf\n");
}

/* ---------------------------------------------------------------------------------------
 * The SI mode with the count columns, the source */

static void test_si_plus_adc_reads_the_sums_that_are_there(void **state)
{
    reader_t r;
    session_values_t row;
    const char *text = HEADER ",adc_gyro_x,adc_acc_a_x\n" ROW_AT("0") ",8274.5,-3\n";
    (void)state;
    assert_int_equal(open_reader(&r, text, strlen(text), 512, 1u << 30, SESSION_MODE_SI_PLUS_ADC),
                     SESSION_OK);
    assert_true(session_stream_has(&r.stream, SESSION_SLOT_ADC_FIRST));
    assert_false(session_stream_has(&r.stream, SESSION_SLOT_ADC_FIRST + 1u));
    assert_int_equal(session_stream_next(&r.stream, &row), SESSION_OK);
    assert_true(row.value[SESSION_SLOT_ADC_FIRST + 8u] == 8274.5);
    assert_true(row.value[SESSION_SLOT_ADC_FIRST] == -3.0);
    assert_true(row.value[SESSION_SLOT_ADC_FIRST + 1u] == 0.0);
    assert_true(row.adc[8] == 0u && row.time_us == 0u);
    assert_true(row.value[SESSION_COL_GYRO_Y] == 0.2);
    assert_int_equal(session_stream_next(&r.stream, &row), SESSION_END);
    free(r.buffer);

    /* Present, they are values like any other: a bad one is an error. */
    expect_message(HEADER ",adc_gyro_x\n" ROW_AT("0") ",x\n", 512, SESSION_MODE_SI_PLUS_ADC,
                   "2, 2:18 s.csv:2: column 'adc_gyro_x': not a number: \"x\"\n");
    expect_message(HEADER ",adc_gyro_x\n" ROW_AT("0") ",x\n", 512, SESSION_MODE_SI, "1, 0:0 \n");
}

static void test_the_source_read_error_and_stream_end(void **state)
{
    reader_t r;
    session_values_t row;
    const char *text = HEADER "\n" ROW_AT("0") "\n" ROW_AT("0.001");
    (void)state;
    assert_int_equal(open_reader(&r, text, strlen(text), 512, 1u << 30, SESSION_MODE_SI),
                     SESSION_OK);
    r.text.fail = true;
    assert_int_equal(session_stream_next(&r.stream, &row), SESSION_OK);
    assert_int_equal(session_stream_next(&r.stream, &row), SESSION_ERROR);
    assert_string_equal(session_stream_error(&r.stream)->message, "s.csv: read error: boom");
    assert_int_equal(session_stream_next(&r.stream, &row), SESSION_ERROR);
    free(r.buffer);

    /* From a stream the last line needs its newline. */
    assert_int_equal(open_reader(&r, text, strlen(text), 512, 1u << 30, SESSION_MODE_SI),
                     SESSION_OK);
    r.source.stream = true;
    assert_int_equal(session_stream_next(&r.stream, &row), SESSION_OK);
    assert_int_equal(session_stream_next(&r.stream, &row), SESSION_ERROR);
    assert_string_equal(session_stream_error(&r.stream)->message,
                        "s.csv:3: the input ended inside this line (cut short?): the last line "
                        "of a pipe, FIFO or terminal must end with a newline");
    free(r.buffer);

    {
        session_stream_t s;
        assert_int_equal(session_stream_open(&s, NULL, NULL, "n.csv", SESSION_MODE_SI),
                         SESSION_ERROR);
        assert_string_equal(session_stream_error(&s)->message, "n.csv: no file");
        assert_int_equal(session_stream_next(&s, &row), SESSION_ERROR);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_pieces_give_what_whole_lines_give),
        cmocka_unit_test(test_a_converted_field_must_fit_in_the_buffer),
        cmocka_unit_test(test_duplicates_among_ignored_names_need_the_whole_header),
        cmocka_unit_test(test_t_as_written_without_a_formatter),
        cmocka_unit_test(test_si_plus_adc_reads_the_sums_that_are_there),
        cmocka_unit_test(test_the_source_read_error_and_stream_end),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
