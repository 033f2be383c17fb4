/* Session CSV reader: the accepted layouts (comments, reordered and extra columns, CRLF,
 * blanks, a missing final newline, rows across buffer refills), numbers as fields and every
 * error path with its exact message, line and column; the ADC mode's columns, counts and
 * frame times. The number parser itself is tests/test_number_text.c's, the frame time's
 * rounding tests/test_replay_frame.c's. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "session_reader.h"
#include "session_text.h"
#include "test_support.h"

/* A row of the ADC mode's columns: the 14 counts 1000 .. 13000 in channel order, then
 * 4294967295 for the last. */
#define ADC_COUNTS "1000,2000,3000,4000,5000,6000,7000,8000,9000,10000,11000,12000,13000"
#define ADC_ROW_AT(t) t ",0.27,0.01,-0.3,1,0,0,0," ADC_COUNTS ",4294967295"

/* ---------------------------------------------------------------------------------------
 * Helpers */

static FILE *file_with(const char *text, size_t length)
{
    FILE *file = tmpfile();
    assert_non_null(file);
    if (length > 0) {
        assert_int_equal(fwrite(text, 1, length, file), length);
    }
    rewind(file);
    return file;
}

typedef struct {
    FILE *file;
    session_reader_t reader;
} fixture_t;

static session_status_t open_text(fixture_t *f, const char *text)
{
    f->file = file_with(text, strlen(text));
    return session_reader_open(&f->reader, f->file, "session.csv");
}

static void done(fixture_t *f)
{
    session_reader_close(&f->reader);
    fclose(f->file);
}

/* Reads rows until the end or an error; returns the final status. */
static session_status_t drain(fixture_t *f, unsigned long *rows)
{
    session_row_t row;
    session_status_t status;
    *rows = 0;
    while ((status = session_reader_next(&f->reader, &row)) == SESSION_OK) {
        (*rows)++;
    }
    return status;
}

static session_status_t open_adc(fixture_t *f, const char *text)
{
    f->file = file_with(text, strlen(text));
    return session_reader_open_mode(&f->reader, f->file, "session.csv", SESSION_MODE_ADC);
}

/* The whole file must fail, at open or at some row, with exactly this error. */
static void expect_error_in(session_mode_t mode, const char *text, const char *message,
                            unsigned long line, long column)
{
    fixture_t f;
    unsigned long rows = 0;
    session_status_t status = mode == SESSION_MODE_ADC ? open_adc(&f, text) : open_text(&f, text);
    if (status == SESSION_OK) {
        status = drain(&f, &rows);
    }
    assert_int_equal(status, SESSION_ERROR);
    assert_string_equal(session_reader_error(&f.reader)->message, message);
    assert_int_equal(session_reader_error(&f.reader)->line, line);
    assert_int_equal(session_reader_error(&f.reader)->column, column);
    done(&f);
}

static void expect_error(const char *text, const char *message, unsigned long line, long column)
{
    expect_error_in(SESSION_MODE_SI, text, message, line, column);
}

static void expect_adc_error(const char *text, const char *message, unsigned long line, long column)
{
    expect_error_in(SESSION_MODE_ADC, text, message, line, column);
}

static void assert_same_double(double actual, double expected)
{
    if (isnan(expected)) {
        assert_true(isnan(actual));
        return;
    }
    if (!(actual == expected) || signbit(actual) != signbit(expected)) {
        fail_msg("got %.17g, expected %.17g", actual, expected);
    }
}

/* ---------------------------------------------------------------------------------------
 * Layouts */

static void test_reads_rows_exactly(void **state)
{
    fixture_t f;
    session_row_t row;
    (void)state;
    assert_int_equal(open_text(&f, "# armpose session\n# seed=1\n" HEADER "\n"
                                   "0,0.1,-0.2,0.3,1.06328389,5.92249411,7.74525366,"
                                   "1.05735622,5.92842178,7.72747064,0.130398008,0.27001895,"
                                   "-0.13849207,0.625003398,0.765493739,0.151911842,"
                                   "0.0176884248\n" ROW_AT("0.001") "\n"),
                     SESSION_OK);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
    assert_same_double(row.t, 0.0);
    assert_true(row.sample.dt_s == 0.0f);
    assert_int_equal(row.sample.sensor_flags, 0);
    assert_true(row.sample.gyro_radps.x == (float)0.1);
    assert_true(row.sample.gyro_radps.y == (float)-0.2);
    assert_true(row.sample.gyro_radps.z == (float)0.3);
    assert_true(row.sample.accel_a_mps2.x == (float)1.06328389);
    assert_true(row.sample.accel_a_mps2.y == (float)5.92249411);
    assert_true(row.sample.accel_a_mps2.z == (float)7.74525366);
    assert_true(row.sample.accel_b_mps2.x == (float)1.05735622);
    assert_true(row.sample.accel_b_mps2.y == (float)5.92842178);
    assert_true(row.sample.accel_b_mps2.z == (float)7.72747064);
    assert_true(row.sample.wrist_m.x == (float)0.130398008);
    assert_true(row.sample.wrist_m.y == (float)0.27001895);
    assert_true(row.sample.wrist_m.z == (float)-0.13849207);
    assert_true(row.sample.hand.w == (float)0.625003398);
    assert_true(row.sample.hand.x == (float)0.765493739);
    assert_true(row.sample.hand.y == (float)0.151911842);
    assert_true(row.sample.hand.z == (float)0.0176884248);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
    assert_same_double(row.t, 0.001);
    assert_true(row.sample.wrist_m.z == (float)-0.3);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_END);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_END);
    done(&f);
}

static void test_reordered_and_extra_columns(void **state)
{
    /* Extra columns hold text that is not a number: they must be stepped over unconverted. */
    fixture_t f;
    session_row_t row;
    (void)state;
    assert_int_equal(
        open_text(&f, "hand_q3,note,hand_q2,hand_q1,hand_q0,wrist_z,wrist_y,wrist_x,"
                      "acc_b_z,acc_b_y,acc_b_x,acc_a_z,acc_a_y,acc_a_x,gyro_z,gyro_y,gyro_x,"
                      "adc_gyro_x,t,true_theta1\n"
                      "0.4,hello,0.3,0.2,0.1,-3,-2,-1,9,8,7,6,5,4,3,2,1,8243,2.5,not-a-number\n"),
        SESSION_OK);
    assert_int_equal(f.reader.stream.field_count, 20);
    assert_int_equal(f.reader.stream.slot_field[SESSION_COL_T], 19);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
    assert_same_double(row.t, 2.5);
    assert_true(row.sample.gyro_radps.x == 1.0f && row.sample.gyro_radps.y == 2.0f &&
                row.sample.gyro_radps.z == 3.0f);
    assert_true(row.sample.accel_a_mps2.x == 4.0f && row.sample.accel_a_mps2.y == 5.0f &&
                row.sample.accel_a_mps2.z == 6.0f);
    assert_true(row.sample.accel_b_mps2.x == 7.0f && row.sample.accel_b_mps2.y == 8.0f &&
                row.sample.accel_b_mps2.z == 9.0f);
    assert_true(row.sample.wrist_m.x == -1.0f && row.sample.wrist_m.y == -2.0f &&
                row.sample.wrist_m.z == -3.0f);
    assert_true(row.sample.hand.w == 0.1f && row.sample.hand.x == 0.2f &&
                row.sample.hand.y == 0.3f && row.sample.hand.z == 0.4f);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_END);
    done(&f);
}

static void test_crlf_is_accepted(void **state)
{
    /* Spreadsheet exports end lines in CRLF; the CR is stripped, never part of a value. */
    fixture_t f;
    session_row_t row;
    (void)state;
    assert_int_equal(open_text(&f, "# from Windows\r\n" HEADER
                                   "\r\n" ROW_AT("0.5") "\r\n" ROW_AT("0.75") "\r\n"),
                     SESSION_OK);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
    assert_same_double(row.t, 0.5);
    assert_true(row.sample.hand.z == 0.0f);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
    assert_same_double(row.t, 0.75);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_END);
    done(&f);
}

static void test_lone_cr_inside_a_line_is_not_a_line_end(void **state)
{
    (void)state;
    /* Old Mac line ends are not supported: the CR ends up inside the last field. */
    expect_error(HEADER "\n" ROW_AT("0") "\r" ROW_AT("1") "\n",
                 "session.csv:2: 33 fields, the header has 17", 2, 0);
}

static void test_blanks_bom_and_missing_final_newline(void **state)
{
    fixture_t f;
    session_row_t row;
    unsigned long rows = 0;
    (void)state;
    assert_int_equal(
        open_text(&f, "\xef\xbb\xbf# bom\n\n   \n  # indented comment\n"
                      " t , gyro_x,gyro_y,gyro_z,acc_a_x,acc_a_y,acc_a_z,acc_b_x,"
                      "acc_b_y,acc_b_z,wrist_x,wrist_y,wrist_z,hand_q0,hand_q1,"
                      "hand_q2,\thand_q3\t\n"
                      " 0.25 , +1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,\t16 \n" ROW_AT("0.5")),
        SESSION_OK);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
    assert_same_double(row.t, 0.25);
    assert_true(row.sample.gyro_radps.x == 1.0f);
    assert_true(row.sample.hand.z == 16.0f);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
    assert_same_double(row.t, 0.5);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_END);
    done(&f);

    /* Trailing blank lines are fine. */
    assert_int_equal(open_text(&f, HEADER "\n" ROW_AT("0") "\n\n\r\n  \n"), SESSION_OK);
    assert_int_equal(drain(&f, &rows), SESSION_END);
    assert_int_equal(rows, 1);
    done(&f);

    /* A header and no rows is a valid, empty session. */
    assert_int_equal(open_text(&f, HEADER), SESSION_OK);
    assert_int_equal(drain(&f, &rows), SESSION_END);
    assert_int_equal(rows, 0);
    done(&f);
}

static void test_non_finite_values_pass_through(void **state)
{
    /* Not a file error: the estimator rejects such a sample and flags it. */
    fixture_t f;
    session_row_t row;
    (void)state;
    assert_int_equal(open_text(&f, HEADER "\n"
                                          "0,nan,inf,-inf,1e39,-1e39,NaN,1,1,1,1,1,1,1,0,0,0\n"),
                     SESSION_OK);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
    assert_true(isnan(row.sample.gyro_radps.x));
    assert_true(isinf(row.sample.gyro_radps.y) && row.sample.gyro_radps.y > 0.0f);
    assert_true(isinf(row.sample.gyro_radps.z) && row.sample.gyro_radps.z < 0.0f);
    /* Beyond the float range: inf, not undefined behaviour. */
    assert_true(isinf(row.sample.accel_a_mps2.x) && row.sample.accel_a_mps2.x > 0.0f);
    assert_true(isinf(row.sample.accel_a_mps2.y) && row.sample.accel_a_mps2.y < 0.0f);
    assert_true(isnan(row.sample.accel_a_mps2.z));
    done(&f);
}

static void test_numbers_in_fields(void **state)
{
    /* Every form of replay/number_text inside a row, blanks around, the field's end
     * found by the conversion: the same doubles as strtod. */
    fixture_t f;
    session_row_t row;
    (void)state;
    assert_int_equal(open_text(&f, HEADER "\n"
                                          "0.30000000000000004, 0x1p-3 ,+.5e1,\t-0X1.8P1,"
                                          "1.00000000000000000000001,nan(1),-0,12e30,"
                                          "0.12345678901234567,1e-400,1E3,5.,7,1,1,0,0\n"),
                     SESSION_OK);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
    assert_same_double(row.t, strtod("0.30000000000000004", NULL));
    assert_true(row.sample.gyro_radps.x == 0.125f);
    assert_true(row.sample.gyro_radps.y == 5.0f);
    assert_true(row.sample.gyro_radps.z == -3.0f);
    assert_true(row.sample.accel_a_mps2.x == 1.0f);
    assert_true(isnan(row.sample.accel_a_mps2.y));
    assert_true(row.sample.accel_a_mps2.z == 0.0f && signbit(row.sample.accel_a_mps2.z));
    assert_true(row.sample.accel_b_mps2.x == (float)12e30);
    assert_true(row.sample.accel_b_mps2.y == (float)strtod("0.12345678901234567", NULL));
    assert_true(row.sample.accel_b_mps2.z == 0.0f);
    assert_true(row.sample.wrist_m.x == 1000.0f);
    assert_true(row.sample.wrist_m.y == 5.0f);
    done(&f);
}

static void test_rows_across_buffer_refills(void **state)
{
    /* ~6 MB of rows of varying length, so lines straddle every refill boundary at some
     * offset; every value must come back exactly. */
    const int count = 40000;
    size_t capacity = (size_t)count * 200u + 4096u;
    char *text = malloc(capacity);
    size_t used = 0;
    fixture_t f;
    session_row_t row;
    int i;
    (void)state;
    assert_non_null(text);
    used += (size_t)snprintf(text + used, capacity - used, "pad," HEADER ",more\n");
    for (i = 0; i < count; i++) {
        int pad = (i * 7919) % 61;
        int n = snprintf(text + used, capacity - used,
                         "%.*s,%.3f,%d,0.5,-0.5,1,2,3,4,5,6,0.1,0.2,0.3,1,0,0,%d,%d\n", pad,
                         "xxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxxx",
                         0.001 * i, i, -i, i % 13);
        assert_true(n > 0 && (size_t)n < capacity - used);
        used += (size_t)n;
    }
    f.file = file_with(text, used);
    free(text);
    assert_int_equal(session_reader_open(&f.reader, f.file, "big.csv"), SESSION_OK);
    for (i = 0; i < count; i++) {
        char expected_t[32];
        assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
        snprintf(expected_t, sizeof expected_t, "%.3f", 0.001 * i);
        assert_same_double(row.t, strtod(expected_t, NULL));
        assert_true(row.sample.gyro_radps.x == (float)i);
        assert_true(row.sample.hand.z == (float)-i);
    }
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_END);
    done(&f);
}

static void test_longest_line(void **state)
{
    /* SESSION_MAX_LINE bytes are accepted (with LF or CRLF), one more is not. */
    /* A header whose first (ignored) column name pads the line to the length wanted. */
    const size_t header_length = strlen(HEADER);
    const size_t pad = SESSION_MAX_LINE - 1 - header_length;
    char *text = malloc(SESSION_MAX_LINE + 64);
    fixture_t f;
    unsigned long rows = 0;
    int crlf;
    (void)state;
    assert_non_null(text);
    for (crlf = 0; crlf < 2; crlf++) {
        memset(text, 'x', pad);
        text[pad] = ',';
        memcpy(text + pad + 1, HEADER, header_length);
        strcpy(text + SESSION_MAX_LINE, crlf ? "\r\n" ROW_AT("0") : "\n" ROW_AT("0"));
        assert_int_equal(open_text(&f, text), SESSION_OK);
        assert_int_equal(f.reader.stream.field_count, 18);
        assert_int_equal(drain(&f, &rows), SESSION_ERROR); /* ROW_AT has no pad column */
        assert_string_equal(session_reader_error(&f.reader)->message,
                            "session.csv:2: 17 fields, the header has 18 (truncated file?)");
        done(&f);
    }
    memset(text, 'x', pad + 1);
    text[pad + 1] = ',';
    memcpy(text + pad + 2, HEADER, header_length);
    strcpy(text + SESSION_MAX_LINE + 1, "\n");
    expect_error(text, "session.csv:1: line longer than 65536 bytes", 1, 0);
    /* A line that never ends within the buffer window (binary junk without newlines). */
    {
        size_t n = 5u * SESSION_MAX_LINE;
        char *junk = malloc(n + 16);
        assert_non_null(junk);
        memcpy(junk, "# c\n", 4);
        memset(junk + 4, 'z', n);
        junk[n + 4] = '\0';
        expect_error(junk, "session.csv:2: line longer than 65536 bytes", 2, 0);
        free(junk);
    }
    free(text);
}

/* ---------------------------------------------------------------------------------------
 * Errors */

static void test_error_empty_file(void **state)
{
    (void)state;
    expect_error("", "session.csv: empty file: no header row", 0, 0);
    expect_error("# only\n\n# comments\n",
                 "session.csv: no header row (only comments or blank lines)", 0, 0);
}

/* A text of `length` bytes that must fail, at open or at some row, with this error. */
static void expect_bytes_error(const char *text, size_t length, const char *name,
                               const char *message, unsigned long line)
{
    fixture_t f;
    unsigned long rows = 0;
    session_status_t status;
    f.file = file_with(text, length);
    status = session_reader_open(&f.reader, f.file, name);
    if (status == SESSION_OK) {
        status = drain(&f, &rows);
    }
    assert_int_equal(status, SESSION_ERROR);
    assert_string_equal(session_reader_error(&f.reader)->message, message);
    assert_int_equal(session_reader_error(&f.reader)->line, line);
    assert_int_equal(session_reader_error(&f.reader)->column, 0);
    done(&f);
}

static void test_error_nul_byte(void **state)
{
    /* A NUL anywhere ends the file with its line, whatever the line would have been. */
    static const char comment[] = "#\0 a comment\n" HEADER "\n" ROW_AT("0") "\n";
    static const char header[] = "t,gy\0ro_x\n" ROW_AT("0") "\n";
    static const char row[] = HEADER "\n" ROW_AT("0") "\n" ROW_AT("0.0\0") "\n";
    static const char last[] = HEADER "\n" ROW_AT("0") "\n0.001\0";
    static const char tail[] = HEADER ",note\n" ROW_AT("0") ",a\0b\n";
    static const char blank[] = HEADER "\n" ROW_AT("0") "\n\0\n";
    (void)state;
    expect_bytes_error(comment, sizeof comment - 1, "s.csv",
                       "s.csv:1: NUL byte (byte 2 of the line): not a text file", 1);
    expect_bytes_error(header, sizeof header - 1, "s.csv",
                       "s.csv:1: NUL byte (byte 5 of the line): not a text file", 1);
    expect_bytes_error(row, sizeof row - 1, "s.csv",
                       "s.csv:3: NUL byte (byte 4 of the line): not a text file", 3);
    expect_bytes_error(last, sizeof last - 1, "s.csv",
                       "s.csv:3: NUL byte (byte 6 of the line): not a text file", 3);
    expect_bytes_error(tail, sizeof tail - 1, "s.csv",
                       "s.csv:2: NUL byte (byte 60 of the line): not a text file", 2);
    expect_bytes_error(blank, sizeof blank - 1, "s.csv",
                       "s.csv:3: NUL byte (byte 1 of the line): not a text file", 3);
    /* Nothing but NUL bytes, more than a line may hold (as /dev/zero gives them): the
     * first one is the error, not the line's length. */
    {
        size_t n = 4u * SESSION_MAX_LINE;
        char *zeros = calloc(n, 1);
        assert_non_null(zeros);
        expect_bytes_error(zeros, n, "zeros",
                           "zeros:1: NUL byte (byte 1 of the line): not a text file", 1);
        /* After a good line, a NUL beyond the longest line's length. */
        memset(zeros, 'x', n);
        zeros[0] = '#';
        zeros[1] = '\n';
        zeros[2u * SESSION_MAX_LINE] = '\0';
        expect_bytes_error(zeros, n, "zeros",
                           "zeros:2: NUL byte (byte 131071 of the line): not a text file", 2);
        free(zeros);
    }
}

static void test_error_names_are_escaped(void **state)
{
    /* The file's name goes into every message: a control character in it must not reach a
     * terminal as itself. */
    (void)state;
    expect_bytes_error("", 0, "a\x1b[31mb\\.csv", "a\\x1b[31mb\\\\.csv: empty file: no header row",
                       0);
}

static void test_error_missing_columns(void **state)
{
    (void)state;
    expect_error("# a\n# b\n"
                 "t,gyro_x,gyro_y,gyro_z,acc_a_x,acc_a_y,acc_a_z,acc_b_x,acc_b_y,"
                 "wrist_x,wrist_y,wrist_z,hand_q0,hand_q1,hand_q2,hand_q3\n" ROW_AT("0") "\n",
                 "session.csv:3: missing column 'acc_b_z'", 3, 0);
    expect_error("t,gyro_x,gyro_z\n",
                 "session.csv:1: missing columns 'gyro_y', 'acc_a_x', 'acc_a_y', 'acc_a_z', "
                 "'acc_b_x', 'acc_b_y', 'acc_b_z', 'wrist_x', 'wrist_y', 'wrist_z', "
                 "'hand_q0', 'hand_q1', 'hand_q2', 'hand_q3'",
                 1, 0);
    /* Names are case sensitive and must match exactly. */
    expect_error("T,gyro_x,gyro_y,gyro_z,acc_a_x,acc_a_y,acc_a_z,acc_b_x,acc_b_y,acc_b_z,"
                 "wrist_x,wrist_y,wrist_z,hand_q0,hand_q1,hand_q2,hand_q3\n",
                 "session.csv:1: missing column 't'", 1, 0);
}

static void test_error_bad_header_names(void **state)
{
    (void)state;
    expect_error(HEADER ",gyro_y\n", "session.csv:1: duplicate column 'gyro_y' (fields 3 and 18)",
                 1, 18);
    /* Duplicates of ignored columns too: the writer was broken. */
    expect_error("x," HEADER ",x\n", "session.csv:1: duplicate column 'x' (fields 1 and 19)", 1,
                 19);
    expect_error(HEADER ",\n", "session.csv:1: field 18 has an empty column name", 1, 18);
    expect_error("\"t\"," HEADER "\n",
                 "session.csv:1: field 1: quoted column names are not supported", 1, 1);
}

static void test_error_too_many_columns(void **state)
{
    char text[8192];
    size_t used;
    unsigned i;
    (void)state;
    used = (size_t)snprintf(text, sizeof text, "%s", HEADER);
    for (i = 17; i < SESSION_MAX_COLUMNS; i++) {
        used += (size_t)snprintf(text + used, sizeof text - used, ",c%u", i);
    }
    snprintf(text + used, sizeof text - used, "\n");
    {
        fixture_t f;
        assert_int_equal(open_text(&f, text), SESSION_OK); /* exactly the limit */
        done(&f);
    }
    snprintf(text + used, sizeof text - used, ",one_more\n");
    expect_error(text, "session.csv:1: 1025 columns, at most 1024 are supported", 1, 0);
}

static void test_error_not_a_number(void **state)
{
    char text[4096];
    int i;
    size_t used;
    (void)state;
    /* Row 57 of the file: the header on line 1, rows from line 2. */
    used = (size_t)snprintf(text, sizeof text, "%s\n", HEADER);
    for (i = 0; i < 55; i++) {
        used += (size_t)snprintf(text + used, sizeof text - used,
                                 "%d,0,0,0,0,0,9.81,0,0,9.81,0.27,0,-0.3,1,0,0,0\n", i);
    }
    snprintf(text + used, sizeof text - used, "55,0,abc,0,0,0,9.81,0,0,9.81,0.27,0,-0.3,1,0,0,0\n");
    expect_error(text, "session.csv:57: column 'gyro_y': not a number: \"abc\"", 57, 3);

    expect_error(HEADER "\n0,0,,0,0,0,9.81,0,0,9.81,0.27,0,-0.3,1,0,0,0\n",
                 "session.csv:2: column 'gyro_y': empty value: \"\"", 2, 3);
    expect_error(HEADER "\n0,0,0,0,0,0,9.81,0,0,9.81,0.27,0,-0.3,1,0,0, \n",
                 "session.csv:2: column 'hand_q3': empty value: \"\"", 2, 17);
    expect_error(HEADER "\n0,0,0,0,0,0,9.81,0,0,9.81,0.27 0.1,0,-0.3,1,0,0,0\n",
                 "session.csv:2: column 'wrist_x': not a number: \"0.27 0.1\"", 2, 11);
    /* Control and non-ASCII bytes are escaped, long fields cut. */
    expect_error(HEADER "\n0,0,0,0,0,0,9.81,0,0,9.81,0.27,0,-0.3,1,\x01\"\xc3\xa9,0,0\n",
                 "session.csv:2: column 'hand_q1': not a number: \"\\x01\\\"\\xc3\\xa9\"", 2, 15);
    expect_error(HEADER "\n0,0,0,0,0,0,9.81,0,0,9.81,0.27,0,-0.3,"
                        "1234567890123456789012345678901234567890123456789x,0,0,0\n",
                 "session.csv:2: column 'hand_q0': not a number: "
                 "\"1234567890123456789012345678901234567890\"...",
                 2, 14);
    /* A '#' after the header. */
    expect_error(HEADER "\n" ROW_AT("0") "\n# late comment\n" ROW_AT("1") "\n",
                 "session.csv:3: comment lines are only allowed before the header", 3, 0);
}

static void test_error_field_count(void **state)
{
    (void)state;
    expect_error(HEADER "\n" ROW_AT("0") "\n" ROW_AT("1") ",7\n",
                 "session.csv:3: 18 fields, the header has 17", 3, 0);
    expect_error(HEADER "\n" ROW_AT("0") "\n1,2,3\n" ROW_AT("2") "\n",
                 "session.csv:3: 3 fields, the header has 17", 3, 0);
    /* The count is reported before a value that only looks bad because fields shifted. */
    expect_error(HEADER "\n0,x,0,0\n", "session.csv:2: 4 fields, the header has 17", 2, 0);
    /* A cut last line. */
    expect_error(HEADER "\n" ROW_AT("0") "\n1,0.1,0.2,0.",
                 "session.csv:3: 4 fields, the header has 17 (truncated file?)", 3, 0);
}

static void test_error_time(void **state)
{
    char text[16384];
    size_t used;
    int i;
    (void)state;
    /* Comment on line 1, header on 2, rows t = 0..0.116 on lines 3..119, then 0.119
     * twice: the repeat is line 121. */
    used = (size_t)snprintf(text, sizeof text, "# c\n%s\n", HEADER);
    for (i = 0; i < 117; i++) {
        used += (size_t)snprintf(text + used, sizeof text - used, ROW_AT("%.3f") "\n", 0.001 * i);
    }
    snprintf(text + used, sizeof text - used, ROW_AT("0.119") "\n" ROW_AT("0.119") "\n");
    expect_error(text, "session.csv:121: t=0.119 does not increase (previous 0.119)", 121, 1);

    expect_error(HEADER "\n" ROW_AT("1.5") "\n" ROW_AT("1.25") "\n",
                 "session.csv:3: t=1.25 does not increase (previous 1.5)", 3, 1);
    expect_error("x,gyro_x,gyro_y,gyro_z,acc_a_x,acc_a_y,acc_a_z,acc_b_x,acc_b_y,acc_b_z,"
                 "wrist_x,wrist_y,wrist_z,hand_q0,hand_q1,hand_q2,hand_q3,t\n"
                 "0,0,0,0,0,0,9.81,0,0,9.81,0.27,0,-0.3,1,0,0,0,nan\n",
                 "session.csv:2: column 't': time must be finite, got nan", 2, 18);
    expect_error(HEADER "\n" ROW_AT("0") "\n" ROW_AT("inf") "\n",
                 "session.csv:3: column 't': time must be finite, got inf", 3, 1);
    /* Shortest round-trip text: not 0.10000000000000001. */
    expect_error(HEADER "\n" ROW_AT("0.1") "\n" ROW_AT("0.1000000000000000055511151231257827") "\n",
                 "session.csv:3: t=0.1 does not increase (previous 0.1)", 3, 1);
}

static void test_error_blank_line_inside_data(void **state)
{
    (void)state;
    expect_error(HEADER "\n" ROW_AT("0") "\n\n  \n" ROW_AT("1") "\n",
                 "session.csv:3: blank line inside the data (more rows follow at line 5)", 3, 0);
}

static void test_error_is_sticky(void **state)
{
    fixture_t f;
    session_row_t row;
    (void)state;
    assert_int_equal(open_text(&f, HEADER "\n0,x,0,0,0,0,0,0,0,0,0,0,0,0,0,0,0\n" ROW_AT("1") "\n"),
                     SESSION_OK);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_ERROR);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_ERROR);
    assert_string_equal(session_reader_error(&f.reader)->message,
                        "session.csv:2: column 'gyro_x': not a number: \"x\"");
    done(&f);
}

static void test_close_is_safe_after_failed_open(void **state)
{
    session_reader_t reader;
    session_row_t row;
    (void)state;
    assert_int_equal(session_reader_open(&reader, NULL, "none.csv"), SESSION_ERROR);
    assert_string_equal(session_reader_error(&reader)->message, "none.csv: no file");
    assert_int_equal(session_reader_next(&reader, &row), SESSION_ERROR);
    session_reader_close(&reader);
    session_reader_close(&reader);
}

static void test_column_names(void **state)
{
    (void)state;
    assert_string_equal(session_column_name(SESSION_COL_T), "t");
    assert_string_equal(session_column_name(SESSION_COL_ACC_B_Z), "acc_b_z");
    assert_string_equal(session_column_name(SESSION_COL_HAND_Q3), "hand_q3");
    assert_string_equal(session_column_name(SESSION_COL_COUNT), "?");
}

/* ---------------------------------------------------------------------------------------
 * ADC mode */

static void test_adc_mode_reads_counts_and_frame_times(void **state)
{
    fixture_t f;
    session_row_t row;
    unsigned i;
    (void)state;
    assert_int_equal(
        open_adc(&f, "# board recording\n" ADC_HEADER "\n" ADC_ROW_AT("0") "\n" ADC_ROW_AT(
                         "0.001") "\n" ADC_ROW_AT("12345.678901") "\n"),
        SESSION_OK);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
    assert_same_double(row.t, 0.0);
    assert_true(row.time_us == 0u);
    for (i = 0; i < 13; i++) {
        assert_int_equal(row.adc[i], 1000u * (i + 1u));
    }
    assert_true(row.adc[13] == 4294967295u);
    assert_true(row.sample.wrist_m.x == (float)0.27 && row.sample.wrist_m.y == (float)0.01 &&
                row.sample.wrist_m.z == (float)-0.3);
    assert_true(row.sample.hand.w == 1.0f && row.sample.hand.x == 0.0f &&
                row.sample.hand.y == 0.0f && row.sample.hand.z == 0.0f);
    /* The front end makes the SI values; the reader leaves them 0. */
    assert_true(row.sample.gyro_radps.x == 0.0f && row.sample.gyro_radps.y == 0.0f &&
                row.sample.gyro_radps.z == 0.0f);
    assert_true(row.sample.accel_a_mps2.z == 0.0f && row.sample.accel_b_mps2.z == 0.0f);
    assert_true(row.sample.dt_s == 0.0f && row.sample.sensor_flags == 0u);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
    assert_true(row.time_us == 1000u); /* 0.001 is a little above or below: rounded */
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
    assert_true(row.time_us == 12345678901u);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_END);
    done(&f);
}

static void test_adc_mode_columns(void **state)
{
    /* Any order, among ignored columns; the SI sensor columns are ignored columns here,
     * garbage included; counts with leading zeros and blanks around. */
    fixture_t f;
    session_row_t row;
    (void)state;
    assert_int_equal(
        open_adc(&f, "adc_gyro_ref_z,note,gyro_x,adc_gyro_ref_y,adc_gyro_ref_x,adc_gyro_z,"
                     "adc_gyro_y,adc_gyro_x,adc_acc_b_x2,adc_acc_b_z,adc_acc_b_y,adc_acc_b_x,"
                     "adc_acc_a_x2,adc_acc_a_z,adc_acc_a_y,adc_acc_a_x,hand_q3,hand_q2,"
                     "hand_q1,hand_q0,wrist_z,wrist_y,wrist_x,t,acc_a_z\n"
                     "14,hi,not-a-number,13,12,11,10,9,8,7,6,5,4,003,\t2, 1 ,0.4,0.3,0.2,"
                     "0.1,-3,-2,-1,2.5,x\n"),
        SESSION_OK);
    assert_int_equal(f.reader.stream.slot_field[SESSION_COL_T], 24);
    assert_int_equal(f.reader.stream.slot_field[SESSION_COL_GYRO_X], 0); /* not looked for */
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
    for (unsigned i = 0; i < SESSION_ADC_COLUMNS; i++) {
        assert_int_equal(row.adc[i], i + 1u);
    }
    assert_true(row.time_us == 2500000u);
    assert_true(row.sample.wrist_m.x == -1.0f && row.sample.hand.z == 0.4f);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_END);
    done(&f);

    /* A full simulator header: the SI sensor columns present and unused. */
    assert_int_equal(open_adc(&f,
                              HEADER "," ADC_NAMES "\n"
                                     "0.002,0.1,0.2,0.3,1,2,9.81,1.5,2.5,9.5,0.27,0.01,-0.3,1,0,"
                                     "0,0," ADC_COUNTS ",0\n"),
                     SESSION_OK);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
    assert_true(row.time_us == 2000u && row.adc[0] == 1000u && row.adc[13] == 0u);
    assert_true(row.sample.gyro_radps.x == 0.0f);
    done(&f);
}

static void test_si_mode_ignores_adc_columns(void **state)
{
    /* The SI mode is as it was: adc_* columns are ignored, whatever they hold. */
    fixture_t f;
    session_row_t row;
    (void)state;
    assert_int_equal(open_text(&f, HEADER ",adc_gyro_x,adc_acc_a_x\n" ROW_AT("-1") ",-5,x\n"),
                     SESSION_OK);
    assert_int_equal(session_reader_next(&f.reader, &row), SESSION_OK);
    assert_same_double(row.t, -1.0);
    assert_true(row.time_us == 0u && row.adc[0] == 0u && row.adc[8] == 0u);
    assert_true(row.sample.gyro_radps.x == (float)0.1);
    done(&f);
}

static void test_adc_mode_missing_columns(void **state)
{
    (void)state;
    expect_adc_error(HEADER "\n" ROW_AT("0") "\n",
                     "session.csv:1: missing columns 'adc_acc_a_x', 'adc_acc_a_y', "
                     "'adc_acc_a_z', 'adc_acc_a_x2', 'adc_acc_b_x', 'adc_acc_b_y', "
                     "'adc_acc_b_z', 'adc_acc_b_x2', 'adc_gyro_x', 'adc_gyro_y', 'adc_gyro_z', "
                     "'adc_gyro_ref_x', 'adc_gyro_ref_y', 'adc_gyro_ref_z'",
                     1, 0);
    expect_adc_error("# c\nt,wrist_x,wrist_y,wrist_z,hand_q0,hand_q1,hand_q2,hand_q3,"
                     "adc_acc_a_x,adc_acc_a_y,adc_acc_a_z,adc_acc_a_x2,adc_acc_b_x,adc_acc_b_y,"
                     "adc_acc_b_z,adc_acc_b_x2,adc_gyro_x,adc_gyro_y,adc_gyro_z,adc_gyro_ref_x,"
                     "adc_gyro_ref_z\n",
                     "session.csv:2: missing column 'adc_gyro_ref_y'", 2, 0);
    expect_adc_error("t,wrist_x,wrist_z,hand_q0,hand_q1,hand_q2,hand_q3," ADC_NAMES "\n",
                     "session.csv:1: missing column 'wrist_y'", 1, 0);
    /* Duplicates still count, looked-for or not. */
    expect_adc_error(ADC_HEADER ",adc_gyro_x\n",
                     "session.csv:1: duplicate column 'adc_gyro_x' (fields 17 and 23)", 1, 23);
}

static void test_adc_mode_bad_counts(void **state)
{
    /* Column 9 is adc_acc_a_x, 22 adc_gyro_ref_z. */
    static const struct {
        const char *count;
        const char *message;
    } cases[] = {
        {"-1", "not a count (0..4294967295, digits only): \"-1\""},
        {"2048.5", "not a count (0..4294967295, digits only): \"2048.5\""},
        {"4294967296", "not a count (0..4294967295, digits only): \"4294967296\""},
        /* Numbers whose double is whole: the text decides. */
        {" 1e3 ", "not a count (0..4294967295, digits only): \"1e3\""},
        {"2048.0", "not a count (0..4294967295, digits only): \"2048.0\""},
        {"1e-400", "not a count (0..4294967295, digits only): \"1e-400\""},
        {"nan", "not a count (0..4294967295, digits only): \"nan\""},
        {"-inf", "not a count (0..4294967295, digits only): \"-inf\""},
        {"12abc", "not a number: \"12abc\""},
        {"", "empty value: \"\""},
    };
    char text[1024];
    char message[256];
    (void)state;
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        snprintf(text, sizeof text,
                 ADC_HEADER "\n" ADC_ROW_AT("0") "\n0.001,0.27,0.01,-0.3,1,0,0,0,%s,"
                                                 "2,3,4,5,6,7,8,9,10,11,12,13,14\n",
                 cases[i].count);
        snprintf(message, sizeof message, "session.csv:3: column 'adc_acc_a_x': %s",
                 cases[i].message);
        expect_adc_error(text, message, 3, 9);
    }
    expect_adc_error(ADC_HEADER "\n0,0.27,0.01,-0.3,1,0,0,0," ADC_COUNTS ",0.5\n",
                     "session.csv:2: column 'adc_gyro_ref_z': not a count (0..4294967295, "
                     "digits only): \"0.5\"",
                     2, 22);
    /* A wrong field count explains the bad value better. */
    expect_adc_error(ADC_HEADER "\n0,0.27,0.01,-0.3,1,0,0,0,-1,2\n",
                     "session.csv:2: 10 fields, the header has 22", 2, 0);
}

static void test_adc_mode_time_range(void **state)
{
    (void)state;
    expect_adc_error(ADC_HEADER "\n" ADC_ROW_AT("-0.001") "\n",
                     "session.csv:2: column 't': ADC mode needs 0 <= t < 2^53 us, got -0.001", 2,
                     1);
    expect_adc_error(ADC_HEADER "\n" ADC_ROW_AT("0") "\n" ADC_ROW_AT("1e10") "\n",
                     "session.csv:3: column 't': ADC mode needs 0 <= t < 2^53 us, got 1e10", 3, 1);
    expect_adc_error(ADC_HEADER "\n" ADC_ROW_AT("0") "\n" ADC_ROW_AT(" 9007199254.740993 ") "\n",
                     "session.csv:3: column 't': ADC mode needs 0 <= t < 2^53 us, got "
                     "9007199254.740993",
                     3, 1);
    /* The SI mode's time rules come first and still hold. */
    expect_adc_error(ADC_HEADER "\n" ADC_ROW_AT("0.5") "\n" ADC_ROW_AT("0.5") "\n",
                     "session.csv:3: t=0.5 does not increase (previous 0.5)", 3, 1);
    expect_adc_error(ADC_HEADER "\n" ADC_ROW_AT("-inf") "\n",
                     "session.csv:2: column 't': time must be finite, got -inf", 2, 1);
    /* Negative t is fine without --adc. */
    {
        fixture_t f;
        unsigned long rows = 0;
        assert_int_equal(open_text(&f, HEADER "\n" ROW_AT("-0.001") "\n"), SESSION_OK);
        assert_int_equal(drain(&f, &rows), SESSION_END);
        assert_int_equal(rows, 1);
        done(&f);
    }
}

static void test_adc_column_names(void **state)
{
    (void)state;
    assert_string_equal(session_adc_column_name(0), "adc_acc_a_x");
    assert_string_equal(session_adc_column_name(3), "adc_acc_a_x2");
    assert_string_equal(session_adc_column_name(8), "adc_gyro_x");
    assert_string_equal(session_adc_column_name(13), "adc_gyro_ref_z");
    assert_string_equal(session_adc_column_name(14), "?");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_reads_rows_exactly),
        cmocka_unit_test(test_reordered_and_extra_columns),
        cmocka_unit_test(test_crlf_is_accepted),
        cmocka_unit_test(test_lone_cr_inside_a_line_is_not_a_line_end),
        cmocka_unit_test(test_blanks_bom_and_missing_final_newline),
        cmocka_unit_test(test_non_finite_values_pass_through),
        cmocka_unit_test(test_numbers_in_fields),
        cmocka_unit_test(test_rows_across_buffer_refills),
        cmocka_unit_test(test_longest_line),
        cmocka_unit_test(test_error_empty_file),
        cmocka_unit_test(test_error_nul_byte),
        cmocka_unit_test(test_error_names_are_escaped),
        cmocka_unit_test(test_error_missing_columns),
        cmocka_unit_test(test_error_bad_header_names),
        cmocka_unit_test(test_error_too_many_columns),
        cmocka_unit_test(test_error_not_a_number),
        cmocka_unit_test(test_error_field_count),
        cmocka_unit_test(test_error_time),
        cmocka_unit_test(test_error_blank_line_inside_data),
        cmocka_unit_test(test_error_is_sticky),
        cmocka_unit_test(test_close_is_safe_after_failed_open),
        cmocka_unit_test(test_column_names),
        cmocka_unit_test(test_adc_mode_reads_counts_and_frame_times),
        cmocka_unit_test(test_adc_mode_columns),
        cmocka_unit_test(test_si_mode_ignores_adc_columns),
        cmocka_unit_test(test_adc_mode_missing_columns),
        cmocka_unit_test(test_adc_mode_bad_counts),
        cmocka_unit_test(test_adc_mode_time_range),
        cmocka_unit_test(test_adc_column_names),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
