/* Posture CSV writer: see posture_writer.h. */
#include "posture_writer.h"

#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define BUFFER_BYTES (256u * 1024u)

static const double pow10_table[10] = {1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9};
static const uint32_t pow10_u32[10] = {1u, 10u, 100u, 1000u, 10000u, 100000u, 1000000u,
                                       10000000u, 100000000u, 1000000000u};

static const char digit_pairs[] =
    "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
    "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
    "8081828384858687888990919293949596979899";

#define TWO_POW_52 4503599627370496.0

/* Round to an integer, half to even, in the current (default: nearest) rounding mode.
 * Adding and removing 2^52 does it without a libm call (nearbyint is one on baseline
 * x86-64), but only where double arithmetic is not carried out in wider registers. */
static double round_to_integer(double x)
{
#if defined(FLT_EVAL_METHOD) && FLT_EVAL_METHOD == 0
    if (fabs(x) < TWO_POW_52) {
        return x >= 0.0 ? (x + TWO_POW_52) - TWO_POW_52 : (x - TWO_POW_52) + TWO_POW_52;
    }
#endif
    return nearbyint(x);
}

/* value * 10^decimals rounded to the nearest integer, ties to even, as printf does: on the
 * exact product, not on its rounded double. For a float input the product is exact anyway
 * (10^9 = 5^9 * 2^9 and 24 + 21 significand bits fit in 53), so the correction only
 * matters for t. */
static double scaled_round(double value, double scale)
{
    double product = value * scale;
    double rounded = round_to_integer(product);
    double fraction = product - rounded;   /* exact (Sterbenz), they are that close */

    if (fraction == 0.5 || fraction == -0.5) {
        /* An apparent tie: the rounding error of the product decides which side the exact
         * value lies on. fma gives that error exactly; this path is rare, so its cost is
         * irrelevant even where fma is emulated. */
        double error = fma(value, scale, -product);
        if (fraction == 0.5 && error > 0.0) {
            rounded += 1.0;
        } else if (fraction == -0.5 && error < 0.0) {
            rounded -= 1.0;
        }
    }
    return rounded;
}

/* `count` digits of value, zero-padded, ending just before `end`. */
static void put_digits_backwards(char *end, uint32_t value, unsigned count)
{
    while (count >= 2) {
        uint32_t pair = value % 100u;
        value /= 100u;
        end -= 2;
        memcpy(end, digit_pairs + 2u * pair, 2);
        count -= 2;
    }
    if (count > 0) {
        end[-1] = (char)('0' + (int)(value % 10u));
    }
}

static size_t format_unsigned(char *out, uint64_t value)
{
    char digits[20];
    size_t count = 0;
    size_t length = 0;
    do {
        digits[count++] = (char)('0' + (int)(value % 10u));
        value /= 10u;
    } while (value > 0);
    while (count > 0) {
        out[length++] = digits[--count];
    }
    return length;
}

size_t posture_format_fixed(char *out, double value, unsigned decimals)
{
    size_t length = 0;
    double rounded;
    uint64_t magnitude;
    uint64_t integer_part;
    uint32_t fraction_part;

    if (!isfinite(value)) {
        memcpy(out, "nan", 3);
        return 3;
    }
    if (decimals > 9u) {
        decimals = 9u;
    }
    rounded = scaled_round(value, pow10_table[decimals]);
    if (!(fabs(rounded) < 9.0e18)) {
        /* Beyond uint64: far outside anything the estimator produces; let printf do it. */
        char wide[POSTURE_FIELD_MAX + 1];
        int n = snprintf(wide, sizeof wide, "%.*f", (int)decimals, value);
        if (n < 0 || (size_t)n > POSTURE_FIELD_MAX) {
            memcpy(out, "nan", 3);
            return 3;
        }
        memcpy(out, wide, (size_t)n);
        return (size_t)n;
    }

    magnitude = (uint64_t)fabs(rounded);
    /* Constant divisors for the two widths in use: a multiply instead of a divide. */
    if (decimals == 9u) {
        integer_part = magnitude / 1000000000u;
        fraction_part = (uint32_t)(magnitude % 1000000000u);
    } else if (decimals == 6u) {
        integer_part = magnitude / 1000000u;
        fraction_part = (uint32_t)(magnitude % 1000000u);
    } else {
        integer_part = magnitude / pow10_u32[decimals];
        fraction_part = (uint32_t)(magnitude % pow10_u32[decimals]);
    }

    if (signbit(value)) {
        out[length++] = '-';      /* printf keeps the sign of -0.0 and of -0.0000000001 */
    }
    length += format_unsigned(out + length, integer_part);
    if (decimals > 0) {
        out[length++] = '.';
        length += decimals;
        put_digits_backwards(out + length, fraction_part, decimals);
    }
    return length;
}

static size_t put_value(char *out, double value, unsigned decimals, unsigned long *nonfinite)
{
    if (!isfinite(value) && nonfinite != NULL) {
        (*nonfinite)++;
    }
    out[0] = ',';
    return 1 + posture_format_fixed(out + 1, value, decimals);
}

static size_t put_quat(char *out, quat_t q, unsigned long *nonfinite)
{
    size_t n = 0;
    n += put_value(out + n, (double)q.w, POSTURE_VALUE_DECIMALS, nonfinite);
    n += put_value(out + n, (double)q.x, POSTURE_VALUE_DECIMALS, nonfinite);
    n += put_value(out + n, (double)q.y, POSTURE_VALUE_DECIMALS, nonfinite);
    n += put_value(out + n, (double)q.z, POSTURE_VALUE_DECIMALS, nonfinite);
    return n;
}

size_t posture_format_row(char *out, double t, const estimator_output_t *output,
                          unsigned long *nonfinite)
{
    size_t n = 0;
    size_t i;

    if (!isfinite(t) && nonfinite != NULL) {
        (*nonfinite)++;
    }
    n += posture_format_fixed(out, t, POSTURE_TIME_DECIMALS);
    n += put_quat(out + n, output->qs, nonfinite);
    n += put_quat(out + n, output->qe, nonfinite);
    n += put_quat(out + n, output->qw, nonfinite);
    for (i = 0; i < 7; i++) {
        n += put_value(out + n, (double)output->theta_rad[i], POSTURE_VALUE_DECIMALS,
                       nonfinite);
    }
    n += put_value(out + n, (double)output->gyro_bias_radps.x, POSTURE_VALUE_DECIMALS,
                   nonfinite);
    n += put_value(out + n, (double)output->gyro_bias_radps.y, POSTURE_VALUE_DECIMALS,
                   nonfinite);
    n += put_value(out + n, (double)output->gyro_bias_radps.z, POSTURE_VALUE_DECIMALS,
                   nonfinite);
    out[n++] = ',';
    n += format_unsigned(out + n, output->flags);
    out[n++] = '\n';
    return n;
}

static void set_failed(posture_writer_t *writer, int error_number)
{
    if (!writer->failed) {
        writer->failed = true;
        writer->error_number = error_number != 0 ? error_number : EIO;
    }
}

static bool drain(posture_writer_t *writer)
{
    if (writer->failed) {
        return false;
    }
    if (writer->used > 0) {
        errno = 0;
        if (fwrite(writer->buffer, 1, writer->used, writer->file) != writer->used) {
            set_failed(writer, errno);
            return false;
        }
        writer->used = 0;
    }
    return true;
}

bool posture_writer_open(posture_writer_t *writer, FILE *file)
{
    memset(writer, 0, sizeof *writer);
    writer->file = file;
    if (file == NULL) {
        set_failed(writer, EINVAL);
        return false;
    }
    writer->capacity = BUFFER_BYTES;
    writer->buffer = malloc(writer->capacity);
    if (writer->buffer == NULL) {
        set_failed(writer, ENOMEM);
        return false;
    }
    memcpy(writer->buffer, POSTURE_HEADER, sizeof POSTURE_HEADER - 1);
    writer->used = sizeof POSTURE_HEADER - 1;
    return true;
}

bool posture_writer_write(posture_writer_t *writer, double t, const estimator_output_t *output)
{
    if (writer->failed) {
        return false;
    }
    if (writer->capacity - writer->used < POSTURE_ROW_MAX && !drain(writer)) {
        return false;
    }
    writer->used += posture_format_row(writer->buffer + writer->used, t, output,
                                       &writer->nonfinite_values);
    writer->rows++;
    return true;
}

bool posture_writer_flush(posture_writer_t *writer)
{
    if (!drain(writer)) {
        return false;
    }
    errno = 0;
    if (fflush(writer->file) != 0 || ferror(writer->file)) {
        set_failed(writer, errno);
        return false;
    }
    return true;
}

void posture_writer_close(posture_writer_t *writer)
{
    free(writer->buffer);
    writer->buffer = NULL;
    writer->used = 0;
    writer->capacity = 0;
}
