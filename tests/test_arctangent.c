/* arctangent2 and arcsine against double precision: the error bounds their header states,
 * over random points of the whole float range, dense sweeps of the unit square and [-1, 1],
 * and the IEEE special cases. */
#include "test_support.h"

#include <float.h>
#include <math.h>
#include <string.h>

#include "armpose/arctangent.h"

/* |got - ref| in units of the float spacing at ref. */
static double ulps(float got, double ref)
{
    float nearest = (float)ref;
    double spacing = (double)nextafterf(fabsf(nearest), INFINITY) - fabs((double)nearest);
    return fabs((double)got - ref) / spacing;
}

static uint32_t next_random(uint32_t *s)
{
    *s ^= *s << 13;
    *s ^= *s >> 17;
    *s ^= *s << 5;
    return *s;
}

static void test_atan2_random_bit_patterns(void **state)
{
    (void)state;
    uint32_t s = 2463534242u;
    double worst = 0.0;
    for (int i = 0; i < 2000000; i++) {
        uint32_t a = next_random(&s), b = next_random(&s);
        float y, x;
        memcpy(&y, &a, sizeof y);
        memcpy(&x, &b, sizeof x);
        if (!isfinite(y) || !isfinite(x) || fabsf(y) + fabsf(x) < 0x1p-100f) {
            continue;
        }
        worst = fmax(worst, ulps(arctangent2(y, x), atan2((double)y, (double)x)));
    }
    assert_true(worst <= 2.2);
}

static void test_atan2_unit_square(void **state)
{
    (void)state;
    double worst = 0.0;
    const int n = 1500;
    for (int i = -n; i <= n; i++) {
        for (int j = -n; j <= n; j++) {
            float y = (float)i / (float)n, x = (float)j / (float)n;
            if (i == 0 && j == 0) {
                continue;
            }
            worst = fmax(worst, ulps(arctangent2(y, x), atan2((double)y, (double)x)));
        }
    }
    assert_true(worst <= 2.2);
}

static void test_asin_whole_domain(void **state)
{
    (void)state;
    double worst = 0.0;
    const int n = 4000000;
    for (int i = 0; i <= n; i++) {
        float s = (float)(-1.0 + 2.0 * (double)i / n);
        worst = fmax(worst, ulps(arcsine(s), asin((double)s)));
    }
    assert_true(worst <= 2.7);
    assert_true(arcsine(1.0f) == 1.57079637050628662f);
}

static void test_special_cases(void **state)
{
    (void)state;
    const float pi = 3.14159274101257324f;
    assert_true(arctangent2(0.0f, 0.0f) == 0.0f && !signbit(arctangent2(0.0f, 0.0f)));
    assert_true(arctangent2(-0.0f, 0.0f) == 0.0f && signbit(arctangent2(-0.0f, 0.0f)));
    assert_true(arctangent2(0.0f, -0.0f) == pi);
    assert_true(arctangent2(-0.0f, -0.0f) == -pi);
    assert_true(arctangent2(0.0f, -1.0f) == pi);
    assert_true(arctangent2(1.0f, 0.0f) == pi / 2.0f);
    assert_true(arctangent2(-1.0f, -0.0f) == -pi / 2.0f);
    assert_true(arctangent2(INFINITY, INFINITY) == pi / 4.0f);
    assert_true(arctangent2(-INFINITY, -INFINITY) == -3.0f * pi / 4.0f);
    assert_true(arctangent2(1.0f, INFINITY) == 0.0f);
    assert_true(arctangent2(FLT_MAX, FLT_MAX) == pi / 4.0f);
    assert_true(isnan(arctangent2(NAN, 1.0f)) && isnan(arctangent2(1.0f, NAN)));
    assert_true(isnan(arcsine(1.0000001f)) && isnan(arcsine(NAN)));
    assert_true(arcsine(0.0f) == 0.0f && arcsine(-1.0f) == -pi / 2.0f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_atan2_random_bit_patterns),
        cmocka_unit_test(test_atan2_unit_square),
        cmocka_unit_test(test_asin_whole_domain),
        cmocka_unit_test(test_special_cases),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
