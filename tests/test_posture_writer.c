/* Posture CSV writer: the fixed-point formatter against printf, exact rows and header,
 * non-finite values, buffering and write errors. */
#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "posture_writer.h"
#include "test_support.h"

static void expect_fixed(double value, unsigned decimals, const char *expected)
{
    char out[POSTURE_FIELD_MAX + 1];
    size_t length = posture_format_fixed(out, value, decimals);
    assert_true(length <= POSTURE_FIELD_MAX);
    out[length] = '\0';
    assert_string_equal(out, expected);
}

/* Formatter output must be printf's for any finite value. */
static void expect_like_printf(double value, unsigned decimals)
{
    char out[POSTURE_FIELD_MAX + 1];
    char expected[POSTURE_FIELD_MAX + 1];
    size_t length = posture_format_fixed(out, value, decimals);
    out[length] = '\0';
    snprintf(expected, sizeof expected, "%.*f", (int)decimals, value);
    if (strcmp(out, expected) != 0) {
        fail_msg("%.17g with %u decimals: got %s, printf gives %s", value, decimals, out,
                 expected);
    }
}

static uint64_t next_u64(uint64_t *state)
{
    uint64_t z = (*state += UINT64_C(0x9e3779b97f4a7c15));
    z = (z ^ (z >> 30)) * UINT64_C(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)) * UINT64_C(0x94d049bb133111eb);
    return z ^ (z >> 31);
}

static double next_unit(uint64_t *state)
{
    return (double)(next_u64(state) >> 11) * 0x1p-53;
}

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
 * Formatter */

static void test_fixed_exact_strings(void **state)
{
    (void)state;
    expect_fixed(0.0, 9, "0.000000000");
    expect_fixed(-0.0, 9, "-0.000000000");
    expect_fixed(1.0, 9, "1.000000000");
    expect_fixed(-1.0, 9, "-1.000000000");
    expect_fixed(0.5, 9, "0.500000000");
    expect_fixed((double)3.14159274f, 9, "3.141592741");
    expect_fixed((double)-0.338567585f, 9, "-0.338567585");
    expect_fixed((double)1e-10f, 9, "0.000000000");
    expect_fixed((double)-1e-10f, 9, "-0.000000000"); /* as printf: the sign is kept */
    expect_fixed(123456789.0, 9, "123456789.000000000");
    expect_fixed(0.001, 6, "0.001000");
    expect_fixed(12345.678, 6, "12345.678000");
    expect_fixed(86399.999, 6, "86399.999000");
    expect_fixed(0.0000004, 6, "0.000000");
    expect_fixed(0.0000006, 6, "0.000001");
    expect_fixed(42.0, 0, "42");
    /* Exact binary ties round half to even, like printf. */
    expect_fixed(0.0009765625, 9, "0.000976562");  /* 2^-10 */
    expect_fixed(0.0029296875, 9, "0.002929688");  /* 3 * 2^-10 */
    expect_fixed(2.5, 0, "2");
    expect_fixed(3.5, 0, "4");
    expect_fixed(-2.5, 0, "-2");
    expect_fixed(0.0000005, 6, "0.000000");        /* 5e-7 is just below the tie */
    /* Beyond the integer fast path: printf's digits. */
    expect_fixed(1e10, 9, "10000000000.000000000");
    expect_fixed(-1e19, 6, "-10000000000000000000.000000");
    expect_fixed((double)FLT_MAX, 9,
                 "340282346638528859811704183484516925440.000000000");
}

static void test_fixed_non_finite_is_nan(void **state)
{
    (void)state;
    expect_fixed((double)NAN, 9, "nan");
    expect_fixed(-(double)NAN, 9, "nan");
    expect_fixed((double)INFINITY, 9, "nan");
    expect_fixed(-(double)INFINITY, 6, "nan");
}

static void test_fixed_longest_value_fits(void **state)
{
    char out[POSTURE_FIELD_MAX + 1];
    size_t length;
    (void)state;
    length = posture_format_fixed(out, -DBL_MAX, 9);
    assert_true(length <= POSTURE_FIELD_MAX);
    out[length] = '\0';
    assert_int_equal(strncmp(out, "-179769313486231570814527423731704356798070567525844996", 55),
                     0);
    assert_string_equal(out + length - 10, ".000000000");
    /* More than 9 decimals are clamped to 9. */
    expect_fixed(0.25, 12, "0.250000000");
}

static void test_fixed_random_floats_like_printf(void **state)
{
    /* Every output value but t is a float: random bit patterns over the magnitudes the
     * estimator produces, and the neighbours of decimal half-way points. */
    uint64_t rng = 7;
    int i;
    (void)state;
    for (i = 0; i < 300000; i++) {
        float magnitude = (float)pow(10.0, 14.0 * next_unit(&rng) - 11.0);
        float value = (float)(next_unit(&rng) - 0.5) * 2.0f * magnitude;
        expect_like_printf((double)value, 9);
        expect_like_printf((double)nextafterf(value, 0.0f), 9);
    }
    for (i = 0; i < 100000; i++) {
        /* Floats nearest to k + 0.5 units of the 9th decimal. */
        double tie = (floor(next_unit(&rng) * 2e9) + 0.5) * 1e-9;
        float value = (float)tie;
        expect_like_printf((double)value, 9);
        expect_like_printf((double)nextafterf(value, 1.0f), 9);
        expect_like_printf((double)nextafterf(value, -1.0f), 9);
    }
}

static void test_fixed_random_times_like_printf(void **state)
{
    /* t is a double: its product with 10^6 is rounded, and apparent ties need the exact
     * rounding error to decide. Times written with more digits than 6 decimals, near ties
     * on purpose, and plain random doubles. */
    uint64_t rng = 11;
    int i;
    (void)state;
    for (i = 0; i < 300000; i++) {
        double k = floor(next_unit(&rng) * 1e10);
        double tie = (k + 0.5) / 1e6;
        expect_like_printf(tie, 6);
        expect_like_printf(nextafter(tie, 0.0), 6);
        expect_like_printf(nextafter(tie, 1e300), 6);
        expect_like_printf(k * 0.001, 6);
        expect_like_printf(next_unit(&rng) * 1e5, 6);
        expect_like_printf(-next_unit(&rng) * 1e3, 6);
    }
}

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
        cmocka_unit_test(test_fixed_exact_strings),
        cmocka_unit_test(test_fixed_non_finite_is_nan),
        cmocka_unit_test(test_fixed_longest_value_fits),
        cmocka_unit_test(test_fixed_random_floats_like_printf),
        cmocka_unit_test(test_fixed_random_times_like_printf),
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
