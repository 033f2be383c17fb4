/* replay/number_text: the fixed-point formatter against printf("%.*f") (ties, negative
 * zero, the 2^53..2^64 region and beyond, every finite double), the parser against strtod
 * to the last bit (the usual decimal forms, long significands, halfway points, subnormals,
 * hex floats), where a scan stops, and the rejected forms. glibc's printf and strtod are
 * exact, so they are the reference. */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "number_text.h"
#include "test_support.h"

/* splitmix64: the doubles below need all 64 bits, which test_support's float helpers do
 * not give. */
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

static double from_bits(uint64_t bits)
{
    double value;
    memcpy(&value, &bits, sizeof value);
    return value;
}

/* A random finite double, every bit pattern equally likely. */
static double next_finite(uint64_t *state)
{
    for (;;) {
        double value = from_bits(next_u64(state));
        if (isfinite(value)) {
            return value;
        }
    }
}

/* ---------------------------------------------------------------------------------------
 * Formatter */

static void expect_fixed(double value, unsigned decimals, const char *expected)
{
    char out[NUMBER_TEXT_FIXED_MAX + 1];
    size_t length = number_text_format_fixed(out, value, decimals);
    assert_true(length <= NUMBER_TEXT_FIXED_MAX);
    out[length] = '\0';
    assert_string_equal(out, expected);
}

/* Formatter output must be printf's for any finite value. */
static void expect_like_printf(double value, unsigned decimals)
{
    char out[NUMBER_TEXT_FIXED_MAX + 1];
    char expected[NUMBER_TEXT_FIXED_MAX + 1];
    size_t length = number_text_format_fixed(out, value, decimals);
    assert_true(length <= NUMBER_TEXT_FIXED_MAX);
    out[length] = '\0';
    snprintf(expected, sizeof expected, "%.*f", (int)decimals, value);
    if (strcmp(out, expected) != 0) {
        fail_msg("%a (%.17g) with %u decimals: got %s, printf gives %s", value, value, decimals,
                 out, expected);
    }
}

/* value, -value and the doubles either side of value: printf's text for each. */
static void expect_neighbourhood_like_printf(double value, unsigned decimals)
{
    expect_like_printf(value, decimals);
    expect_like_printf(-value, decimals);
    expect_like_printf(nextafter(value, 0.0), decimals);
    expect_like_printf(nextafter(value, HUGE_VAL), decimals);
}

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
    expect_fixed(0.9999999996, 9, "1.000000000"); /* the fraction carries */
    expect_fixed(-9.9999996, 6, "-10.000000");
    /* Exact binary ties round half to even, like printf. */
    expect_fixed(0.0009765625, 9, "0.000976562"); /* 2^-10 */
    expect_fixed(0.0029296875, 9, "0.002929688"); /* 3 * 2^-10 */
    expect_fixed(2.5, 0, "2");
    expect_fixed(3.5, 0, "4");
    expect_fixed(-2.5, 0, "-2");
    expect_fixed(0.5, 0, "0");
    expect_fixed(-0.5, 0, "-0");
    expect_fixed(4503599627370495.5, 0, "4503599627370496"); /* 2^52 - 0.5 */
    expect_fixed(0.0000005, 6, "0.000000");                  /* 5e-7 is just below the tie */
    /* Scaled beyond 2^53: the digits of the exact value (the old formatters printed
     * 8999999999.000000512 here, the rounding error of value * 10^9). */
    expect_fixed(8999999999.0, 9, "8999999999.000000000");
    expect_fixed(9007199.254740993, 9, "9007199.254740993");
    expect_fixed(18446744073.709551615, 9, "18446744073.709552765");
    /* Beyond 2^64 and up to DBL_MAX. */
    expect_fixed(1e10, 9, "10000000000.000000000");
    expect_fixed(-1e19, 6, "-10000000000000000000.000000");
    expect_fixed(18446744073709551616.0, 0, "18446744073709551616");   /* 2^64 */
    expect_fixed(18446744073709549568.0, 1, "18446744073709549568.0"); /* 2^64 - 2^11 */
    expect_fixed((double)FLT_MAX, 9, "340282346638528859811704183484516925440.000000000");
}

static void test_fixed_non_finite_is_nan(void **state)
{
    (void)state;
    expect_fixed((double)NAN, 9, "nan");
    expect_fixed(-(double)NAN, 9, "nan");
    expect_fixed((double)INFINITY, 9, "nan");
    expect_fixed(-(double)INFINITY, 6, "nan");
    expect_fixed((double)INFINITY, 0, "nan");
}

static void test_fixed_longest_value_fits(void **state)
{
    char out[NUMBER_TEXT_FIXED_MAX + 1];
    size_t length;
    (void)state;
    length = number_text_format_fixed(out, -DBL_MAX, 9);
    assert_int_equal(length, NUMBER_TEXT_FIXED_MAX);
    out[length] = '\0';
    assert_int_equal(strncmp(out, "-179769313486231570814527423731704356798070567525844996", 55),
                     0);
    assert_string_equal(out + length - 10, ".000000000");
    expect_like_printf(-DBL_MAX, 9);
    expect_like_printf(DBL_MAX, 0);
    /* More than 9 decimals are clamped to 9. */
    expect_fixed(0.25, 12, "0.250000000");
    expect_fixed(1e300, 99,
                 "10000000000000000525047602552044202487044685811081591549158541155118024579889081"
                 "95786371375080447864043704443832883878176942523235360430575644792184786706982848"
                 "38720092657580373783023379478809005936895323497079994508111903896764088007465274"
                 "2780142494579258788820056842838115669472196386865459400540160.000000000");
}

static void test_fixed_short_below_10_pow_19(void **state)
{
    /* The header's bound for the target's buffer: 21 characters while the rounded scaled
     * value is below 10^19. */
    char out[NUMBER_TEXT_FIXED_MAX + 1];
    (void)state;
    assert_int_equal(number_text_format_fixed(out, -9999999999.4999990, 9), 21);
    assert_int_equal(number_text_format_fixed(out, -999999999999999.9, 4), 21);
    assert_int_equal(number_text_format_fixed(out, -9999999999999997952.0, 0), 20);
    assert_int_equal(number_text_format_fixed(out, -0.123456789, 9), 12);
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

static void test_fixed_exact_binary_ties_like_printf(void **state)
{
    /* value * 10^d = n + 1/2 exactly needs value = integer + odd / 2^(d+1): every such tie
     * for every d, with integer parts up to 2^39, and the doubles either side. */
    uint64_t rng = 13;
    unsigned decimals;
    int i;
    (void)state;
    for (decimals = 0; decimals <= 9; decimals++) {
        for (i = 0; i < 20000; i++) {
            double scale = pow(2.0, -(double)(decimals + 1));
            double odd = (double)(2u * (next_u64(&rng) % (1u << decimals)) + 1u);
            double integer = floor(ldexp(next_unit(&rng), (int)(next_u64(&rng) % 40u)));
            expect_neighbourhood_like_printf(integer + odd * scale, decimals);
        }
    }
}

static void test_fixed_beyond_2_pow_53_like_printf(void **state)
{
    /* The region where value * 10^d no longer fits a double's integers: 2^53 to 2^64 and
     * past it, for every number of decimals. */
    uint64_t rng = 17;
    unsigned decimals;
    int i;
    (void)state;
    for (decimals = 0; decimals <= 9; decimals++) {
        double low = ldexp(1.0, 53) / pow(10.0, (double)decimals);
        for (i = 0; i < 30000; i++) {
            /* Scaled magnitude from 2^53 to 2^72, log-uniform. */
            expect_neighbourhood_like_printf(low * pow(2.0, 19.0 * next_unit(&rng)), decimals);
        }
        expect_like_printf(low, decimals);
        expect_like_printf(nextafter(low, 0.0), decimals);
        expect_like_printf(9e18 / pow(10.0, (double)decimals), decimals);
        expect_like_printf(nextafter(18446744073709551616.0, 0.0), decimals);
        expect_like_printf(18446744073709551616.0, decimals);
    }
}

static void test_fixed_every_finite_double_like_printf(void **state)
{
    /* Random bit patterns: every exponent, subnormals, the largest values. */
    uint64_t rng = 19;
    int i;
    (void)state;
    for (i = 0; i < 60000; i++) {
        double value = next_finite(&rng);
        expect_like_printf(value, (unsigned)(i % 10));
    }
    expect_like_printf(4.9406564584124654e-324, 9);
    expect_like_printf(-2.2250738585072014e-308, 9);
}

static void test_unsigned(void **state)
{
    char out[NUMBER_TEXT_UNSIGNED_MAX + 1];
    size_t length;
    (void)state;
    length = number_text_format_unsigned(out, 0);
    out[length] = '\0';
    assert_string_equal(out, "0");
    length = number_text_format_unsigned(out, 4294967295u);
    out[length] = '\0';
    assert_string_equal(out, "4294967295");
    length = number_text_format_unsigned(out, UINT64_MAX);
    assert_int_equal(length, NUMBER_TEXT_UNSIGNED_MAX);
    out[length] = '\0';
    assert_string_equal(out, "18446744073709551615");
}

/* ---------------------------------------------------------------------------------------
 * Parser */

static double parse_ok(const char *text)
{
    double value = 12345.0;
    if (!number_text_parse_double(text, strlen(text), &value)) {
        fail_msg("'%s' was not parsed", text);
    }
    return value;
}

/* text parses, to strtod's double to the last bit (the sign of zero and nan included). */
static void expect_like_strtod(const char *text)
{
    double expected = strtod(text, NULL);
    double actual = parse_ok(text);
    if (isnan(expected)) {
        if (!isnan(actual) || signbit(actual) != signbit(expected)) {
            fail_msg("'%s': got %a, expected %a", text, actual, expected);
        }
    } else if (memcmp(&actual, &expected, sizeof actual) != 0) {
        fail_msg("'%s': got %a (%.17g), expected %a (%.17g)", text, actual, actual, expected,
                 expected);
    }
}

static void test_parse_matches_strtod_exactly(void **state)
{
    static const char *const cases[] = {
        "0",
        "-0",
        "+0",
        "0.0",
        "-0.000",
        "1",
        "-1",
        "+3",
        "1.5",
        "-1.5",
        "0.001",
        "9.81",
        "1e-5",
        "1E3",
        "1e+3",
        "-2.5e-3",
        "1.23456789e+02",
        "-0.00844684453",
        "7.74525366",
        "0.130398008",
        "00001.2500",
        ".5",
        "5.",
        "-.25",
        "5.e3",
        "123456789012345",
        "9007199254740991",
        "9007199254740992",
        "9007199254740993",
        "0.9007199254740991",
        "1e22",
        "1e-22",
        "1e23",
        "12e30",
        "4.5e37",
        "1e-23",
        "4.9e-324",
        "2.2250738585072014e-308",
        "1.7976931348623157e308",
        "1e400",
        "-1e400",
        "1e-400",
        "0x1p-3",
        "-0X1.8P1",
        "inf",
        "-inf",
        "INF",
        "Infinity",
        "-iNfInItY",
        "nan",
        "-nan",
        "NaN",
        "nan()",
        "nan(0x1f_Z)",
        "1234567890123456789012",
        "0.000000000000000000001",
        "3.141592653589793",
        "100000000000000000000000",
        "1e0000000000000000000000003",
        "1e-99999999999999",
        "1e99999999999999",
        "0e99999999999999",
        /* 17 to 19 significant digits: beyond 2^53 the old fast path rounded twice. */
        "0.12345678901234567",
        "0.1234567890123456789",
        "9999999999999999999",
        "1.7976931348623157e300",
        "-8.9884656743115795e-10",
        "0.30000000000000004",
        "2.7182818284590452353",
        "9007199254740993e-5",
        "18446744073709551615",
        "18446744073709551617e3",
    };
    size_t i;
    (void)state;
    for (i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        expect_like_strtod(cases[i]);
    }
}

static void test_parse_boundaries_like_strtod(void **state)
{
    /* Half the least subnormal (2^-1075 = 2.4703282292062327208...e-324) either side,
     * the subnormal-normal boundary, the overflow threshold 2^1024 - 2^970
     * (1.797693134862315807937...e308, a tie that goes to inf). */
    static const char *const cases[] = {
        "2.4703282292062327e-324",
        "2.4703282292062328e-324",
        "2.47032822920623272088284396434110686182529901307162382212792841250337753635104375932"
        "6497571622e-324",
        "2.47032822920623272088284396434110686182529901307162382212792841250337753635104375932"
        "6497571623e-324",
        "4.9406564584124654e-324",
        "7.4109846876186982e-324",
        "7.4109846876186981e-324",
        "2.2250738585072011e-308",
        "2.2250738585072012e-308",
        "2.2250738585072009e-308",
        "2.225073858507201136057409796709131975934819546351645648e-308",
        "1.7976931348623158e308",
        "1.7976931348623159e308",
        "179769313486231580793728971405303415079934132710037826936173778980444968292764750946"
        "649017977587207096330286416692887910946555547851940402630657488671505820681908902000"
        "708383676273854845817711531764475730270069855571366959622842914819860834936475292719"
        "074168444365510704342711559699508093042880177904174497791",
        "179769313486231580793728971405303415079934132710037826936173778980444968292764750946"
        "649017977587207096330286416692887910946555547851940402630657488671505820681908902000"
        "708383676273854845817711531764475730270069855571366959622842914819860834936475292719"
        "074168444365510704342711559699508093042880177904174497792",
        "1e-324",
        "1e-325",
        "9e-324",
        "1e309",
        "1e308",
        "5e-324",
        "-5e-324",
        "3e-324",
    };
    size_t i;
    (void)state;
    for (i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        expect_like_strtod(cases[i]);
    }
}

static void test_parse_random_against_strtod(void **state)
{
    /* The formats writers use: %.9g (scripts/armpose/session.py), %.6f, %.3e, %.17g
     * (every double round-trips), and longer ones; all to the last bit. */
    static const char *const formats[] = {"%.9g", "%.6f", "%.3e", "%.17g", "%.25e", "%.40g"};
    uint64_t rng = 42;
    char text[128];
    int i;
    (void)state;
    for (i = 0; i < 240000; i++) {
        double magnitude = pow(10.0, 12.0 * next_unit(&rng) - 6.0);
        double value = (next_unit(&rng) - 0.5) * magnitude;
        snprintf(text, sizeof text, formats[i % 6], value);
        expect_like_strtod(text);
    }
    for (i = 0; i < 60000; i++) {
        /* Every exponent, subnormals included. */
        double value = next_finite(&rng);
        snprintf(text, sizeof text, i % 2 == 0 ? "%.17g" : "%.9g", value);
        expect_like_strtod(text);
    }
}

static void test_parse_halfway_points_like_strtod(void **state)
{
    /* The exact midpoint of two neighbouring doubles (a tie: the even one), written in
     * full, and just either side of it: the cases a shortcut gets wrong. Midpoints of
     * doubles from 1e-140 up have at most 400 significant digits. Long double (64-bit
     * significand on x86-64) holds the midpoint exactly. */
    uint64_t rng = 23;
    char text[600];
    int i;
    (void)state;
    if (LDBL_MANT_DIG < 64) {
        skip();
    }
    for (i = 0; i < 3000; i++) {
        double low = pow(10.0, 440.0 * next_unit(&rng) - 140.0) * (1.0 + next_unit(&rng));
        double high = nextafter(low, HUGE_VAL);
        long double middle;
        if (!isfinite(high)) {
            continue;
        }
        middle = ((long double)low + (long double)high) / 2.0L;
        snprintf(text, sizeof text, "%.399Le", middle);
        expect_like_strtod(text);
        snprintf(text, sizeof text, "%.30Le", nextafterl(middle, 0.0L));
        expect_like_strtod(text);
        snprintf(text, sizeof text, "%.30Le", nextafterl(middle, HUGE_VALL));
        expect_like_strtod(text);
        snprintf(text, sizeof text, "%.20Le", middle);
        expect_like_strtod(text);
    }
}

static void test_parse_digit_limit(void **state)
{
    /* NUMBER_TEXT_DIGITS_MAX significant digits are read exactly; one more is refused;
     * leading zeros do not count. */
    char text[NUMBER_TEXT_DIGITS_MAX + 1200];
    double value = 0.0;
    size_t i;
    (void)state;
    memset(text, '7', NUMBER_TEXT_DIGITS_MAX);
    memcpy(text + NUMBER_TEXT_DIGITS_MAX, "e-250", 6);
    expect_like_strtod(text);
    text[0] = '0'; /* 399 significant digits */
    expect_like_strtod(text);
    memset(text, '7', NUMBER_TEXT_DIGITS_MAX + 1);
    text[NUMBER_TEXT_DIGITS_MAX + 1] = '\0';
    assert_false(number_text_parse_double(text, strlen(text), &value));
    memcpy(text, "0.", 2);
    for (i = 2; i < 1100; i++) {
        text[i] = '0';
    }
    memcpy(text + 1100, "123", 4);
    expect_like_strtod(text); /* 1.23e-1098: zero, from 3 significant digits */
    memcpy(text + 1100, "123e1100", 9);
    expect_like_strtod(text);
}

static void test_parse_hex_like_strtod(void **state)
{
    static const char *const cases[] = {
        "0x1p0",
        "0x1.8",
        "0x.8p1",
        "0X1P-1074",
        "0x1p-1075",
        "0x1.8p-1075",
        "0x1.0000000000001p-1075",
        "0x1p-1076",
        "0x0.0000000000001p-1022",
        "0x0.fffffffffffffp-1022",
        "0x1.fffffffffffffp1023",
        "0x1.fffffffffffff8p1023",
        "0x1.fffffffffffff7ffffp1023",
        "0x1p1024",
        "0x123456789abcdef0123",
        "0x1.00000000000008p0",
        "0x1.00000000000008000000000000000001p0",
        "0x1.00000000000018p0",
        "0x1.00000000000007ffffffffffffffffffp0",
        "0x0000000000000000000001p4",
        "-0x0p99",
        "0x.0000000000000000000000000001p100",
        "0x1p99999999999",
        "0x1p-99999999999",
    };
    uint64_t rng = 29;
    char text[64];
    size_t i;
    (void)state;
    for (i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        expect_like_strtod(cases[i]);
    }
    for (i = 0; i < 30000; i++) {
        snprintf(text, sizeof text, "%a", next_finite(&rng));
        expect_like_strtod(text);
    }
}

static void test_parse_rejects(void **state)
{
    static const char *const cases[] = {
        "",         "abc",   "1e",   "1e+",   "1e-",      "e5",   "1.2.3",   "--1",   "+-1",
        "+",        "-",     ".",    "1,2",   " 1",       "1 ",   "\t1",     "\v1",   "0x",
        "1e5x",     "1x",    "nan(", "nan(1", "nan(a b)", "inf5", "infinit", "1..",   "1_000",
        "\xd9\xa1", "0x.p1", "0xg",  "0x1p",  "0x1p+",    "-.e1", ".e1",     "1e5.5",
    };
    size_t i;
    (void)state;
    for (i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        double value = 7.0;
        if (number_text_parse_double(cases[i], strlen(cases[i]), &value)) {
            fail_msg("'%s' was accepted as %.17g", cases[i], value);
        }
        assert_true(value == 7.0);
    }
}

static void test_scan_stops_where_strtod_stops(void **state)
{
    /* The scan is strtod's end pointer (without its leading white space). */
    static const char *const cases[] = {
        "1.5,2",     "1e5x",  "1e",       "1e+",       "inf5", "infinit", "infinity!",
        "nan(abc)x", "nan(",  "nan(a b)", "0x",        "0x1p", "0x.p1",   "0x1.8p1z",
        "1.2.3",     "12abc", "+.5e-3,",  "-0,",       "5.e",  "7e-",     "0xg",
        "0x1P+3;",   "NAN",   "1_000",    "00.00e00x",
    };
    size_t i;
    (void)state;
    for (i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        char *end = NULL;
        double expected = strtod(cases[i], &end);
        double actual = 0.0;
        size_t taken = number_text_scan_double(cases[i], strlen(cases[i]), &actual);
        if (taken != (size_t)(end - cases[i])) {
            fail_msg("'%s': took %zu characters, strtod %td", cases[i], taken, end - cases[i]);
        }
        if (!isnan(expected) && memcmp(&actual, &expected, sizeof actual) != 0) {
            fail_msg("'%s': got %a, expected %a", cases[i], actual, expected);
        }
    }
    {
        double value = 3.0;
        assert_int_equal(number_text_scan_double("x1", 2, &value), 0);
        assert_int_equal(number_text_scan_double("-", 1, &value), 0);
        assert_true(value == 3.0);
    }
}

static void test_parse_uses_length_not_terminator(void **state)
{
    /* Fields are slices of a line buffer: the parser must stop at the length. */
    double value = 0.0;
    (void)state;
    assert_true(number_text_parse_double("1.25,99", 4, &value));
    assert_true(value == 1.25);
    assert_true(number_text_parse_double("inf,1", 3, &value));
    assert_true(isinf(value));
    assert_true(number_text_parse_double("12e30", 2, &value));
    assert_true(value == 12.0);
    assert_true(number_text_parse_double("0x1p3", 3, &value));
    assert_true(value == 1.0);
    assert_false(number_text_parse_double("1.25\0"
                                          "5",
                                          6, &value));
    assert_false(number_text_parse_double("1.25", 0, &value));
    /* Over the digit limit: not a number any writer produces. */
    {
        char long_text[600];
        memset(long_text, '1', sizeof long_text);
        assert_false(number_text_parse_double(long_text, sizeof long_text, &value));
    }
}

static void test_round_trip(void **state)
{
    /* What the formatter writes reads back as the nearest double to that text, and %.17g
     * text of any double reads back as that double. */
    uint64_t rng = 31;
    char text[NUMBER_TEXT_FIXED_MAX + 1];
    int i;
    (void)state;
    for (i = 0; i < 50000; i++) {
        double value = next_finite(&rng);
        double back = 0.0;
        size_t length = number_text_format_fixed(text, value, 9);
        text[length] = '\0';
        expect_like_strtod(text);
        snprintf(text, sizeof text, "%.17g", value);
        assert_true(number_text_parse_double(text, strlen(text), &back));
        assert_memory_equal(&back, &value, sizeof value);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fixed_exact_strings),
        cmocka_unit_test(test_fixed_non_finite_is_nan),
        cmocka_unit_test(test_fixed_longest_value_fits),
        cmocka_unit_test(test_fixed_short_below_10_pow_19),
        cmocka_unit_test(test_fixed_random_floats_like_printf),
        cmocka_unit_test(test_fixed_random_times_like_printf),
        cmocka_unit_test(test_fixed_exact_binary_ties_like_printf),
        cmocka_unit_test(test_fixed_beyond_2_pow_53_like_printf),
        cmocka_unit_test(test_fixed_every_finite_double_like_printf),
        cmocka_unit_test(test_unsigned),
        cmocka_unit_test(test_parse_matches_strtod_exactly),
        cmocka_unit_test(test_parse_boundaries_like_strtod),
        cmocka_unit_test(test_parse_random_against_strtod),
        cmocka_unit_test(test_parse_halfway_points_like_strtod),
        cmocka_unit_test(test_parse_digit_limit),
        cmocka_unit_test(test_parse_hex_like_strtod),
        cmocka_unit_test(test_parse_rejects),
        cmocka_unit_test(test_scan_stops_where_strtod_stops),
        cmocka_unit_test(test_parse_uses_length_not_terminator),
        cmocka_unit_test(test_round_trip),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
