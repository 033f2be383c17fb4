/* Posture CSV rows for the emulated target: see emu_format.h. */
#include "emu_format.h"

#include <float.h>
#include <math.h>
#include <string.h>

static const double pow10_table[10] = {1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9};
static const uint32_t pow10_u32[10] = {1u, 10u, 100u, 1000u, 10000u, 100000u, 1000000u,
                                       10000000u, 100000000u, 1000000000u};

#define TWO_POW_52 4503599627370496.0
#define RANGE_LIMIT 9.0e18

/* Nearest integer, ties to even: adding and removing 2^52 leaves no fraction bits. The
 * target's double arithmetic (libgcc's soft-float) is IEEE binary64 with no wider
 * intermediate, which the trick needs. */
static double round_to_integer(double x)
{
    return x >= 0.0 ? (x + TWO_POW_52) - TWO_POW_52 : (x - TWO_POW_52) + TWO_POW_52;
}

/* a * b - fl(a * b) exactly (Dekker's product with Veltkamp's split), for |a|, |b| far from
 * overflow: what fma(a, b, -p) would give. */
static double product_error(double a, double b, double p)
{
    const double split = 134217729.0; /* 2^27 + 1 */
    double ca = split * a;
    double a_high = ca - (ca - a);
    double a_low = a - a_high;
    double cb = split * b;
    double b_high = cb - (cb - b);
    double b_low = b - b_high;
    return ((a_high * b_high - p) + a_high * b_low + a_low * b_high) + a_low * b_low;
}

/* value * scale rounded to the nearest integer, ties to even, on the exact product (as
 * printf rounds the exact decimal expansion). */
static double scaled_round(double value, double scale)
{
    double product = value * scale;
    double rounded = round_to_integer(product);
    double fraction = product - rounded;

    if (fraction == 0.5 || fraction == -0.5) {
        /* An apparent tie: the rounding error of the product says which side the exact
         * value is on. */
        double error = product_error(value, scale, product);
        if (fraction == 0.5 && error > 0.0) {
            rounded += 1.0;
        } else if (fraction == -0.5 && error < 0.0) {
            rounded -= 1.0;
        }
        /* Otherwise the exact value is on the side rounding already chose, or a true tie
         * that went to even. */
    }
    return rounded;
}

size_t emu_format_unsigned(char *out, uint64_t value)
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

size_t emu_format_fixed(char *out, double value, unsigned decimals)
{
    size_t length = 0;
    double rounded;
    uint64_t magnitude;
    uint64_t integer_part;
    uint32_t fraction_part;
    unsigned i;

    if (!isfinite(value)) {
        memcpy(out, "nan", 3);
        return 3;
    }
    if (decimals > 9u) {
        decimals = 9u;
    }
    rounded = scaled_round(value, pow10_table[decimals]);
    if (!(fabs(rounded) < RANGE_LIMIT)) {
        return 0;
    }
    magnitude = (uint64_t)fabs(rounded);
    integer_part = magnitude / pow10_u32[decimals];
    fraction_part = (uint32_t)(magnitude % pow10_u32[decimals]);

    if (signbit(value)) {
        out[length++] = '-';
    }
    length += emu_format_unsigned(out + length, integer_part);
    if (decimals > 0) {
        out[length++] = '.';
        for (i = decimals; i > 0; i--) {
            out[length + i - 1] = (char)('0' + (int)(fraction_part % 10u));
            fraction_part /= 10u;
        }
        length += decimals;
    }
    return length;
}

/* ",value"; false if out of range. */
static bool put_value(char *out, size_t *n, double value, unsigned decimals,
                      uint32_t *nonfinite)
{
    size_t length;
    if (!isfinite(value)) {
        (*nonfinite)++;
    }
    out[*n] = ',';
    length = emu_format_fixed(out + *n + 1, value, decimals);
    *n += 1 + length;
    return length > 0;
}

size_t emu_format_row(char *out, double t, const estimator_output_t *o, uint32_t *nonfinite)
{
    const float values[22] = {
        o->qs.w, o->qs.x, o->qs.y, o->qs.z,
        o->qe.w, o->qe.x, o->qe.y, o->qe.z,
        o->qw.w, o->qw.x, o->qw.y, o->qw.z,
        o->theta_rad[0], o->theta_rad[1], o->theta_rad[2], o->theta_rad[3],
        o->theta_rad[4], o->theta_rad[5], o->theta_rad[6],
        o->gyro_bias_radps.x, o->gyro_bias_radps.y, o->gyro_bias_radps.z,
    };
    size_t n;
    size_t i;
    bool ok;

    if (!isfinite(t)) {
        (*nonfinite)++;
    }
    n = emu_format_fixed(out, t, EMU_TIME_DECIMALS);
    ok = n > 0;
    for (i = 0; i < sizeof values / sizeof values[0]; i++) {
        ok = put_value(out, &n, (double)values[i], EMU_VALUE_DECIMALS, nonfinite) && ok;
    }
    out[n++] = ',';
    n += emu_format_unsigned(out + n, o->flags);
    out[n++] = '\n';
    return ok ? n : 0;
}
