/* Session rows as ADC frames (replay/replay_frame.h): the frame time against an
 * independent exact reference (128-bit integers, no 15625 split), at the simulator's times,
 * on exact halves, at the 2^53 us limit, on every kind of double; and the count grammar. */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "replay_frame.h"
#include "test_support.h"

__extension__ typedef unsigned __int128 u128;

/* round(t * 10^6), halves up, straight from the bits; false when out of range. */
static bool reference_time_us(double t, uint64_t *out)
{
    uint64_t bits;
    memcpy(&bits, &t, sizeof bits);
    int biased = (int)((bits >> 52) & 0x7ffu);
    uint64_t m = bits & ((UINT64_C(1) << 52) - 1u);
    if (biased == 0x7ff || (t < 0.0)) {
        return false;
    }
    if (t == 0.0) {
        *out = 0;
        return true;
    }
    int k = biased == 0 ? -1074 : biased - 1075;
    if (biased != 0) {
        m |= UINT64_C(1) << 52;
    }
    u128 product = (u128)m * 1000000u;
    u128 value;
    if (k >= 0) {
        return false; /* t >= 2^52 s */
    } else if (k < -100) {
        value = 0;
    } else {
        unsigned shift = (unsigned)-k;
        value = (product >> shift) + ((product >> (shift - 1u)) & 1u);
    }
    if (value >= ((u128)1 << 53)) {
        return false;
    }
    *out = (uint64_t)value;
    return true;
}

static void expect_time(double t, bool ok, uint64_t expected)
{
    uint64_t got = 0xdeadbeefu;
    bool result = replay_frame_time_us(t, &got);
    if (result != ok || (ok && got != expected)) {
        fail_msg("t=%.17g (%a): got %d %llu, expected %d %llu", t, t, result,
                 (unsigned long long)got, ok, (unsigned long long)expected);
    }
    if (!ok) {
        assert_true(got == 0xdeadbeefu); /* left alone */
    }
}

static void test_simulator_times_are_whole_milliseconds(void **state)
{
    /* The simulator's t = k / 1000, written %.9g: up to 10^7 rows (2.8 hours). */
    (void)state;
    for (uint64_t k = 0; k < 10000000u; k++) {
        uint64_t got;
        assert_true(replay_frame_time_us((double)k / 1000.0, &got));
        if (got != k * 1000u) {
            fail_msg("k=%llu: %llu", (unsigned long long)k, (unsigned long long)got);
        }
    }
}

static void test_rounding_and_halves(void **state)
{
    (void)state;
    expect_time(0.0, true, 0);
    expect_time(-0.0, true, 0);
    expect_time(1e-6, true, 1);
    expect_time(0.4e-6, true, 0);
    expect_time(0.6e-6, true, 1);
    /* Exact halves in binary: 1/128 s = 7812.5 us, 3/128 s = 23437.5 us; halves go up. */
    expect_time(1.0 / 128.0, true, 7813);
    expect_time(3.0 / 128.0, true, 23438);
    expect_time(nextafter(1.0 / 128.0, 0.0), true, 7812);
    /* 2^-21 s = 0.476837... us; 2^-20 s = 0.953674... us. */
    expect_time(ldexp(1.0, -21), true, 0);
    expect_time(ldexp(1.0, -20), true, 1);
    expect_time(4.9e-324, true, 0); /* the smallest subnormal */
    expect_time(2.2250738585072014e-308, true, 0);
    expect_time(12345.678901, true, 12345678901u);
}

static void test_range(void **state)
{
    /* 2^53 us is 9007199254.740992 s: walk the doubles across it. Each must be accepted
     * exactly while it rounds below 2^53 us, refused from the first that does not. */
    double t = 9007199254.740992;
    int accepted = 0;
    int refused = 0;
    (void)state;
    for (int i = 0; i < 8; i++) {
        t = nextafter(t, 0.0);
    }
    for (int i = 0; i < 16; i++) {
        uint64_t expected = 0;
        bool ok = reference_time_us(t, &expected);
        expect_time(t, ok, expected);
        if (ok) {
            assert_int_equal(refused, 0);
            assert_true(expected < (UINT64_C(1) << 53));
            accepted++;
        } else {
            refused++;
        }
        t = nextafter(t, INFINITY);
    }
    assert_true(accepted > 0 && refused > 0);
    expect_time(1e10, false, 0);
    expect_time(1e300, false, 0);
    expect_time(-1e-300, false, 0);
    expect_time(-4.9e-324, false, 0);
    expect_time(-0.001, false, 0);
    expect_time(INFINITY, false, 0);
    expect_time(-INFINITY, false, 0);
    expect_time(NAN, false, 0);
}

static void test_random_doubles_match_the_reference(void **state)
{
    /* Random bit patterns over the exponents that matter (2^-30 .. 2^34 s: sub-microsecond
     * to beyond the limit): every result, in range or not, as the reference's. */
    test_rng_t rng = test_rng_seeded(53);
    (void)state;
    for (int i = 0; i < 2000000; i++) {
        uint64_t r1 = (uint64_t)(test_uniform(&rng, 0.0f, 1.0f) * 16777216.0f);
        uint64_t r2 = (uint64_t)(test_uniform(&rng, 0.0f, 1.0f) * 16777216.0f);
        uint64_t r3 = (uint64_t)(test_uniform(&rng, 0.0f, 1.0f) * 16.0f);
        uint64_t fraction = ((r1 << 28) ^ (r2 << 4) ^ r3) & ((UINT64_C(1) << 52) - 1u);
        int exponent = (int)test_uniform(&rng, -30.0f, 35.0f);
        uint64_t bits = ((uint64_t)(exponent + 1023) << 52) | fraction;
        double t;
        uint64_t expected = 0;
        memcpy(&t, &bits, sizeof t);
        bool ok = reference_time_us(t, &expected);
        expect_time(t, ok, expected);
    }
}

static bool count_of(const char *text, uint32_t *count)
{
    return replay_frame_count(text, strlen(text), count);
}

static void test_counts(void **state)
{
    uint32_t count = 7;
    (void)state;
    assert_true(count_of("0", &count) && count == 0);
    assert_true(count_of("16380", &count) && count == 16380);
    assert_true(count_of("0000000000000016380", &count) && count == 16380);
    assert_true(count_of("4294967295", &count) && count == 4294967295u);
    count = 7;
    /* Numbers, but not counts: a double would make some of them whole. */
    static const char *const refused[] = {
        "",    "4294967296", "99999999999999999999999",
        "-1",  "-0",         "+5",
        "0.5", "2048.0",     "2048.0000000000001",
        "1e3", "1e-400",     "0x10",
        "nan", "inf",        " 5",
        "5 ",  "5x",
    };
    for (size_t i = 0; i < sizeof refused / sizeof refused[0]; i++) {
        if (count_of(refused[i], &count)) {
            fail_msg("accepted \"%s\"", refused[i]);
        }
    }
    assert_int_equal(count, 7); /* left alone */
    /* The length bounds the text: no terminator needed. */
    assert_true(replay_frame_count("123456", 3, &count) && count == 123);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_simulator_times_are_whole_milliseconds),
        cmocka_unit_test(test_rounding_and_halves),
        cmocka_unit_test(test_range),
        cmocka_unit_test(test_random_doubles_match_the_reference),
        cmocka_unit_test(test_counts),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
