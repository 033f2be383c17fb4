/* Posture CSV writer: exact rows and header, non-finite values, buffering and write errors.
 * The number formatter itself is tests/test_number_text.c's. */
#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "posture_writer.h"
#include "test_support.h"

static estimator_output_t sample_output(void)
{
    estimator_output_t output;
    memset(&output, 0, sizeof output);
    output.qs = (quat_t){0.885761559f, 0.318457603f, 0.058103539f, 0.332618892f};
    output.qe = (quat_t){0.985705674f, 0.0f, -0.168476418f, 0.0f};
    output.qw = (quat_t){1.0f, -0.0f, 0.5f, -0.25f};
    output.theta_rad[0] = 0.539692163f;
    output.theta_rad[1] = 0.659306049f;
    output.theta_rad[2] = 0.178756312f;
    output.theta_rad[3] = -0.338567585f;
    output.theta_rad[4] = -3.14159274f;
    output.theta_rad[5] = 3.14159274f;
    output.theta_rad[6] = 12.5f;
    output.gyro_bias_radps = (vec3_t){1.7718e-5f, -3.246e-5f, 0.0f};
    output.flags = 4294967295u;
    return output;
}

/* ---------------------------------------------------------------------------------------
 * Rows */

static void test_row_exact(void **state)
{
    char out[POSTURE_ROW_MAX + 1];
    estimator_output_t output = sample_output();
    unsigned long nonfinite = 0;
    size_t length;
    (void)state;
    length = posture_format_row(out, 12.0015, &output, &nonfinite);
    assert_true(length <= POSTURE_ROW_MAX);
    out[length] = '\0';
    assert_string_equal(out, "12.001500,"
                             "0.885761559,0.318457603,0.058103539,0.332618892,"
                             "0.985705674,0.000000000,-0.168476418,0.000000000,"
                             "1.000000000,-0.000000000,0.500000000,-0.250000000,"
                             "0.539692163,0.659306049,0.178756312,-0.338567585,"
                             "-3.141592741,3.141592741,12.500000000,"
                             "0.000017718,-0.000032460,0.000000000,4294967295\n");
    assert_int_equal(nonfinite, 0);

    output.flags = 0;
    length = posture_format_row(out, 0.0, &output, NULL);
    out[length] = '\0';
    assert_string_equal(out + length - 3, ",0\n");
    assert_int_equal(strncmp(out, "0.000000,", 9), 0);
}

static void test_row_non_finite_values(void **state)
{
    char out[POSTURE_ROW_MAX + 1];
    estimator_output_t output = sample_output();
    unsigned long nonfinite = 0;
    size_t length;
    (void)state;
    output.qe.y = NAN;
    output.theta_rad[6] = -INFINITY;
    output.gyro_bias_radps.z = INFINITY;
    length = posture_format_row(out, 1.0, &output, &nonfinite);
    out[length] = '\0';
    assert_string_equal(out, "1.000000,"
                             "0.885761559,0.318457603,0.058103539,0.332618892,"
                             "0.985705674,0.000000000,nan,0.000000000,"
                             "1.000000000,-0.000000000,0.500000000,-0.250000000,"
                             "0.539692163,0.659306049,0.178756312,-0.338567585,"
                             "-3.141592741,3.141592741,nan,"
                             "0.000017718,-0.000032460,nan,4294967295\n");
    assert_int_equal(nonfinite, 3);
}

static void test_row_longest_fits(void **state)
{
    /* Every field at its widest: the bound the writer's buffer management relies on. */
    char out[POSTURE_ROW_MAX + 1];
    estimator_output_t output;
    size_t length;
    int i;
    (void)state;
    output.qs = (quat_t){-FLT_MAX, -FLT_MAX, -FLT_MAX, -FLT_MAX};
    output.qe = output.qs;
    output.qw = output.qs;
    for (i = 0; i < 7; i++) {
        output.theta_rad[i] = -FLT_MAX;
    }
    output.gyro_bias_radps = (vec3_t){-FLT_MAX, -FLT_MAX, -FLT_MAX};
    output.flags = 4294967295u;
    length = posture_format_row(out, -DBL_MAX, &output, NULL);
    assert_true(length <= POSTURE_ROW_MAX);
    assert_int_equal(out[length - 1], '\n');
}

/* ---------------------------------------------------------------------------------------
 * Writer */

static char *read_all(FILE *file, size_t *length)
{
    long size;
    char *text;
    assert_int_equal(fseek(file, 0, SEEK_END), 0);
    size = ftell(file);
    assert_true(size >= 0);
    rewind(file);
    text = malloc((size_t)size + 1);
    assert_non_null(text);
    assert_int_equal(fread(text, 1, (size_t)size, file), (size_t)size);
    text[size] = '\0';
    *length = (size_t)size;
    return text;
}

static void test_writer_header_only(void **state)
{
    FILE *file = tmpfile();
    posture_writer_t writer;
    size_t length;
    char *text;
    (void)state;
    assert_non_null(file);
    assert_true(posture_writer_open(&writer, file));
    assert_true(posture_writer_flush(&writer));
    posture_writer_close(&writer);
    text = read_all(file, &length);
    assert_string_equal(text, "t,qs0,qs1,qs2,qs3,qe0,qe1,qe2,qe3,qw0,qw1,qw2,qw3,"
                              "theta1,theta2,theta3,theta4,theta5,theta6,theta7,"
                              "bias_x,bias_y,bias_z,flags\n");
    free(text);
    fclose(file);
}

static void test_writer_many_rows(void **state)
{
    /* Several buffer drains; the file must be the header plus every row, in order. */
    const int count = 20000;
    FILE *file = tmpfile();
    posture_writer_t writer;
    estimator_output_t output = sample_output();
    char row[POSTURE_ROW_MAX + 1];
    size_t length;
    size_t offset;
    char *text;
    int i;
    (void)state;
    assert_non_null(file);
    assert_true(posture_writer_open(&writer, file));
    for (i = 0; i < count; i++) {
        output.flags = (uint32_t)i;
        assert_true(posture_writer_write(&writer, 0.001 * i, &output));
    }
    assert_true(posture_writer_flush(&writer));
    assert_int_equal(writer.rows, count);
    assert_int_equal(writer.nonfinite_values, 0);
    posture_writer_close(&writer);

    text = read_all(file, &length);
    assert_int_equal(strncmp(text, POSTURE_HEADER, strlen(POSTURE_HEADER)), 0);
    offset = strlen(POSTURE_HEADER);
    for (i = 0; i < count; i++) {
        size_t n;
        output.flags = (uint32_t)i;
        n = posture_format_row(row, 0.001 * i, &output, NULL);
        assert_true(offset + n <= length);
        if (memcmp(text + offset, row, n) != 0) {
            fail_msg("row %d differs", i);
        }
        offset += n;
    }
    assert_int_equal(offset, length);
    free(text);
    fclose(file);
}

static void test_writer_counts_non_finite(void **state)
{
    FILE *file = tmpfile();
    posture_writer_t writer;
    estimator_output_t output = sample_output();
    (void)state;
    assert_non_null(file);
    assert_true(posture_writer_open(&writer, file));
    output.qs.w = NAN;
    assert_true(posture_writer_write(&writer, 0.0, &output));
    assert_true(posture_writer_write(&writer, (double)NAN, &output));
    assert_true(posture_writer_flush(&writer));
    assert_int_equal(writer.nonfinite_values, 3);
    posture_writer_close(&writer);
    fclose(file);
}

static void test_writer_reports_disk_full(void **state)
{
    /* /dev/full fails every write with ENOSPC: the error must surface at the latest in
     * the flush, and stay. */
    FILE *file = fopen("/dev/full", "wb");
    posture_writer_t writer;
    estimator_output_t output = sample_output();
    int i;
    bool ok = true;
    (void)state;
    if (file == NULL) {
        skip();
    }
    assert_true(posture_writer_open(&writer, file));
    for (i = 0; i < 100000 && ok; i++) {
        ok = posture_writer_write(&writer, 0.001 * i, &output);
    }
    assert_false(ok && posture_writer_flush(&writer));
    assert_true(writer.failed);
    assert_int_equal(writer.error_number, ENOSPC);
    assert_false(posture_writer_write(&writer, 1e9, &output));
    assert_false(posture_writer_flush(&writer));
    posture_writer_close(&writer);
    fclose(file);
}

static void test_writer_open_null(void **state)
{
    posture_writer_t writer;
    (void)state;
    assert_false(posture_writer_open(&writer, NULL));
    assert_int_equal(writer.error_number, EINVAL);
    posture_writer_close(&writer);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_row_exact),
        cmocka_unit_test(test_row_non_finite_values),
        cmocka_unit_test(test_row_longest_fits),
        cmocka_unit_test(test_writer_header_only),
        cmocka_unit_test(test_writer_many_rows),
        cmocka_unit_test(test_writer_counts_non_finite),
        cmocka_unit_test(test_writer_reports_disk_full),
        cmocka_unit_test(test_writer_open_null),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
