/* The fixed-point numeric layer (armpose/fixed/fixed_point.h): rounding to nearest with
 * ties toward +infinity, saturation at the int32 limits, the Q formats' range and
 * resolution, and the scaled scalars' relative precision. References are exact integer
 * arithmetic (a 128-bit GCC extension, host only) or double where double is exact. */
#include "test_support.h"

#include <math.h>

#include "armpose/fixed/fixed_point.h"

__extension__ typedef __int128 wide_t;

/* Exact floor(x / 2^s + 1/2). */
static int64_t reference_round_shift(int64_t x, int s)
{
    if (s == 0) {
        return x;
    }
    wide_t num = (wide_t)x + ((wide_t)1 << (s - 1));
    wide_t den = (wide_t)1 << s;
    wide_t q = num / den;
    if (num % den != 0 && num < 0) {
        q -= 1; /* C division truncates; floor wanted */
    }
    return (int64_t)q;
}

static int64_t random_int64(test_rng_t *rng)
{
    uint64_t hi = (uint64_t)(test_uniform(rng, 0.0f, 1.0f) * 4294967296.0f);
    uint64_t lo = (uint64_t)(test_uniform(rng, 0.0f, 1.0f) * 4294967296.0f);
    int shift = (int)test_uniform(rng, 0.0f, 63.0f);
    return (int64_t)((hi << 32) ^ lo) >> shift;
}

static void test_round_shift_is_round_half_up(void **state)
{
    (void)state;
    /* Exhaustive over every x in [-4096, 4096] and shift in [0, 12]: every tie occurs. */
    for (int s = 0; s <= 12; s++) {
        for (int64_t x = -4096; x <= 4096; x++) {
            assert_int_equal(fx_round_shift(x, s), reference_round_shift(x, s));
        }
    }
    /* Ties go up: -1.5 -> -1, -0.5 -> 0, 0.5 -> 1, 2.5 -> 3. */
    assert_int_equal(fx_round_shift(-3, 1), -1);
    assert_int_equal(fx_round_shift(-1, 1), 0);
    assert_int_equal(fx_round_shift(1, 1), 1);
    assert_int_equal(fx_round_shift(5, 1), 3);
    test_rng_t rng = test_rng_seeded(1);
    for (int i = 0; i < 200000; i++) {
        int64_t x = random_int64(&rng);
        int s = 1 + i % 63;
        assert_int_equal(fx_round_shift(x, s), reference_round_shift(x, s));
    }
    /* The limits, where adding the half first would overflow. */
    assert_int_equal(fx_round_shift(INT64_MAX, 1), (int64_t)1 << 62);
    assert_int_equal(fx_round_shift(INT64_MIN, 1), INT64_MIN / 2);
    assert_int_equal(fx_round_shift(INT64_MAX, 63), 1);
    assert_int_equal(fx_round_shift(INT64_MIN, 63), -1);
    assert_int_equal(fx_round_shift(INT64_MAX, 64), 0);
}

static void test_shift_saturates_left(void **state)
{
    (void)state;
    assert_int_equal(fx_shift64(3, 2), 12);
    assert_int_equal(fx_shift64(-3, 2), -12);
    assert_int_equal(fx_shift64(-3, -1), -1);
    assert_int_equal(fx_shift64((int64_t)1 << 61, 2), INT64_MAX);
    assert_int_equal(fx_shift64(-((int64_t)1 << 61), 2), INT64_MIN);
    assert_int_equal(fx_shift64(1, 63), INT64_MAX);
    assert_int_equal(fx_shift(1 << 30, 1), INT32_MAX);
    assert_int_equal(fx_shift(-(1 << 30), 1), INT32_MIN);
    assert_int_equal(fx_shift(-(1 << 29), 1), -(1 << 30));
}

static void test_add_sub_neg_saturate(void **state)
{
    (void)state;
    assert_int_equal(fx_add(INT32_MAX, 1), INT32_MAX);
    assert_int_equal(fx_add(INT32_MIN, -1), INT32_MIN);
    assert_int_equal(fx_sub(INT32_MIN, 1), INT32_MIN);
    assert_int_equal(fx_sub(INT32_MAX, -1), INT32_MAX);
    assert_int_equal(fx_neg(INT32_MIN), INT32_MAX);
    assert_int_equal(fx_add(-5, 3), -2);
    test_rng_t rng = test_rng_seeded(2);
    for (int i = 0; i < 100000; i++) {
        int32_t a = (int32_t)(random_int64(&rng) >> 32);
        int32_t b = (int32_t)(random_int64(&rng) >> 32);
        int64_t sum = (int64_t)a + b;
        int64_t expected = sum > INT32_MAX ? INT32_MAX : sum < INT32_MIN ? INT32_MIN : sum;
        assert_int_equal(fx_add(a, b), expected);
    }
}

static void test_mul_rounds_and_saturates(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(3);
    for (int i = 0; i < 200000; i++) {
        int32_t a = (int32_t)(random_int64(&rng) >> 32);
        int32_t b = (int32_t)(random_int64(&rng) >> 32);
        int shift = i % 40;
        int64_t exact = reference_round_shift((int64_t)a * b, shift);
        int64_t expected = exact > INT32_MAX ? INT32_MAX : exact < INT32_MIN ? INT32_MIN : exact;
        assert_int_equal(fx_mul(a, b, shift), expected);
    }
    /* Q1.30: (-2) * (-2) = 4 saturates just below 2; 1 * 1 = 1 exactly. */
    assert_int_equal(fx_mul_unit(INT32_MIN, INT32_MIN), INT32_MAX);
    assert_int_equal(fx_mul_unit(1 << 30, 1 << 30), 1 << 30);
    assert_int_equal(fx_mul_unit(INT32_MIN, INT32_MAX), INT32_MIN);
    /* The smallest products round: 2^-30 * 2^-1 = 2^-31 is a tie and goes up to 2^-30. */
    assert_int_equal(fx_mul_unit(1, 1 << 29), 1);
    assert_int_equal(fx_mul_unit(-1, 1 << 29), 0);
}

static void test_div_rounds_to_nearest(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(4);
    for (int i = 0; i < 100000; i++) {
        int32_t a = (int32_t)(random_int64(&rng) >> 40);
        int32_t b = (int32_t)(random_int64(&rng) >> 33);
        if (b == 0) {
            continue;
        }
        double exact = ldexp((double)a, 20) / (double)b;
        int32_t q = fx_div(a, b, 20);
        if (fabs(exact) < 2.0e9) {
            assert_true(fabs((double)q - exact) <= 0.5);
        }
    }
    assert_int_equal(fx_div(1, 0, 30), INT32_MAX);
    assert_int_equal(fx_div(-1, 0, 30), INT32_MIN);
    assert_int_equal(fx_div(1 << 30, 1, 30), INT32_MAX);
    assert_int_equal(fx_div(3, 2, 0), 2); /* 1.5 away from zero */
    assert_int_equal(fx_div(-3, 2, 0), -2);
}

static void test_clz(void **state)
{
    (void)state;
    assert_int_equal(fx_clz32(0), 32);
    assert_int_equal(fx_clz64(0), 64);
    for (int i = 0; i < 32; i++) {
        assert_int_equal(fx_clz32((uint32_t)1 << i), 31 - i);
    }
    for (int i = 0; i < 64; i++) {
        assert_int_equal(fx_clz64((uint64_t)1 << i), 63 - i);
        assert_int_equal(fx_clz64(((uint64_t)1 << i) | 1u), 63 - i);
    }
}

/* Each quantity's Q format: range limit, resolution, saturation beyond. */
static void test_q_format_limits(void **state)
{
    (void)state;
    static const struct {
        int frac;
        double max_needed; /* the largest magnitude the pipeline must hold */
    } formats[] = {
        {FX_UNIT_FRAC, 1.0},               /* quaternion components, unit vectors */
        {FX_ANGLE_FRAC, 3.14159265358979}, /* atan2 output */
        {FX_RATE_FRAC, 20.0},              /* max_rate_radps */
        {FX_ACCEL_FRAC, 20.0 * 9.81},      /* max_accel_mps2 */
        {FX_LENGTH_FRAC, 8.0},             /* wrist distances, with margin over the 0.57 m reach */
        {FX_TIME_FRAC, 1.0},               /* dt, max_gap_s = 0.1 */
    };
    for (size_t i = 0; i < sizeof formats / sizeof formats[0]; i++) {
        int f = formats[i].frac;
        double top = ldexp(1.0, 31 - f); /* exclusive */
        assert_true(formats[i].max_needed < top);
        assert_int_equal(fx_from_double(formats[i].max_needed * 1.0000001, f) < INT32_MAX, 1);
        assert_int_equal(fx_from_double(top, f), INT32_MAX);
        assert_int_equal(fx_from_double(-top, f), INT32_MIN);
        assert_int_equal(fx_from_double(2.0 * top, f), INT32_MAX);
        assert_int_equal(fx_from_double(-2.0 * top, f), INT32_MIN);
        /* One LSB resolves; half an LSB is a tie and rounds up, just below it rounds down. */
        double lsb = ldexp(1.0, -f);
        assert_int_equal(fx_from_double(lsb, f), 1);
        assert_int_equal(fx_from_double(0.5 * lsb, f), 1);
        assert_int_equal(fx_from_double(-0.5 * lsb, f), 0);
        assert_int_equal(fx_from_double(0.49 * lsb, f), 0);
        assert_true(fx_to_double(fx_from_double(formats[i].max_needed, f), f) -
                        formats[i].max_needed <=
                    0.5 * lsb);
    }
    assert_int_equal(fx_from_double(NAN, 30), 0);
    assert_int_equal(fx_from_double(INFINITY, 30), INT32_MAX);
    assert_int_equal(fx_from_double(-INFINITY, 30), INT32_MIN);
}

static void assert_normalised(fx_scaled_t a)
{
    if (a.m == 0) {
        assert_int_equal(a.e, FX_SCALED_ZERO_EXP);
        return;
    }
    int32_t mag = a.m < 0 ? -a.m : a.m;
    assert_true(mag >= (1 << 29) && mag < (1 << 30));
}

static double random_magnitude(test_rng_t *rng, float lo_exp, float hi_exp)
{
    double sign = test_uniform(rng, 0.0f, 1.0f) < 0.5f ? -1.0 : 1.0;
    return sign * ldexp(1.0 + (double)test_uniform(rng, 0.0f, 1.0f),
                        (int)test_uniform(rng, lo_exp, hi_exp));
}

/* Scaled scalars keep 30 significant bits: relative error <= 2^-30 per conversion and per
 * operation (one rounding of a 30-bit mantissa, 2^-29 of the smallest mantissa, halved). */
static void test_scaled_relative_precision(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(5);
    double worst_conv = 0.0, worst_mul = 0.0, worst_add = 0.0;
    for (int i = 0; i < 200000; i++) {
        double a = random_magnitude(&rng, -120.0f, 120.0f);
        double b = random_magnitude(&rng, -120.0f, 120.0f);
        fx_scaled_t sa = fx_scaled_from_double(a), sb = fx_scaled_from_double(b);
        assert_normalised(sa);
        double ra = fx_scaled_to_double(sa), rb = fx_scaled_to_double(sb);
        worst_conv = fmax(worst_conv, fabs(ra - a) / fabs(a));
        fx_scaled_t p = fx_scaled_mul(sa, sb);
        assert_normalised(p);
        worst_mul = fmax(worst_mul, fabs(fx_scaled_to_double(p) - ra * rb) / fabs(ra * rb));
        /* Sums of like magnitudes (cancellation aside, which no format avoids). */
        double c = fabs(ra) * (1.0 + (double)test_uniform(&rng, 0.0f, 1.0f));
        fx_scaled_t sc = fx_scaled_from_double(c);
        double rc = fx_scaled_to_double(sc);
        fx_scaled_t s = fx_scaled_add(fx_scaled_from_double(fabs(ra)), sc);
        assert_normalised(s);
        worst_add =
            fmax(worst_add, fabs(fx_scaled_to_double(s) - (fabs(ra) + rc)) / (fabs(ra) + rc));
    }
    print_message("scaled: conversion %.3g, mul %.3g, add %.3g (relative; bound 2^-30 = %.3g)\n",
                  worst_conv, worst_mul, worst_add, ldexp(1.0, -30));
    assert_true(worst_conv <= ldexp(1.0, -30));
    assert_true(worst_mul <= ldexp(1.0, -30));
    assert_true(worst_add <= ldexp(1.0, -30));
    /* Zero and the tiny exponents an added process noise meets. */
    fx_scaled_t zero = fx_scaled_from_double(0.0);
    assert_int_equal(zero.m, 0);
    assert_int_equal(fx_scaled_add(zero, fx_scaled_from_double(1e-15)).m,
                     fx_scaled_from_double(1e-15).m);
    assert_int_equal(fx_scaled_mul(zero, fx_scaled_from_double(3.0)).m, 0);
    /* Far apart exponents: the smaller vanishes (rounded), the larger is kept exactly. */
    fx_scaled_t big = fx_scaled_from_double(1.0);
    fx_scaled_t tiny = fx_scaled_from_double(1e-30);
    assert_true(fx_scaled_to_double(fx_scaled_add(big, tiny)) == 1.0);
    /* To a Q format: rounded, saturated, underflow to 0. */
    assert_int_equal(fx_scaled_to_q(fx_scaled_from_double(0.75), 30), 3 << 28);
    assert_int_equal(fx_scaled_to_q(fx_scaled_from_double(5.0), 30), INT32_MAX);
    assert_int_equal(fx_scaled_to_q(fx_scaled_from_double(-5.0), 30), INT32_MIN);
    assert_int_equal(fx_scaled_to_q(fx_scaled_from_double(1e-12), 30), 0);
    assert_int_equal(fx_scaled_to_q(fx_scaled_from_double(1e-300), 30), 0);
    assert_int_equal(fx_scaled_to_q(fx_scaled_from_q(-12345, 20), 20), -12345);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_round_shift_is_round_half_up),
        cmocka_unit_test(test_shift_saturates_left),
        cmocka_unit_test(test_add_sub_neg_saturate),
        cmocka_unit_test(test_mul_rounds_and_saturates),
        cmocka_unit_test(test_div_rounds_to_nearest),
        cmocka_unit_test(test_clz),
        cmocka_unit_test(test_q_format_limits),
        cmocka_unit_test(test_scaled_relative_precision),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
