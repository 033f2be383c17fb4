/* Fixed-point numeric layer of the ARITH=fixed build (README.md in this folder): Q formats
 * named by quantity, saturating arithmetic on int32 with int64 intermediates, one rounding
 * rule, and a scaled scalar (mantissa and exponent) for the few values whose range no single
 * Q format covers (variances, information, process noise).
 *
 * Rounding: every right shift that drops bits rounds to nearest, ties toward +infinity
 * (floor(x / 2^s + 1/2)). It costs one shift and one add more than truncation, and unlike
 * truncation it has no bias of half an LSB per operation, which would drift the covariance
 * recursion over 600,000 steps. Saturation: results beyond int32 clamp to INT32_MAX or
 * INT32_MIN (never INT32_MIN + 1 asymmetry games: callers keep magnitudes below 2^31 - 1).
 *
 * Requires two's complement int32_t/int64_t (C99 7.18.1.1 guarantees it for the exact-width
 * types) and an arithmetic right shift of negative values, which C99 leaves to the
 * implementation; fixed_point.c refuses to compile where it is not so. */
#ifndef ARMPOSE_FIXED_POINT_H
#define ARMPOSE_FIXED_POINT_H

#include <stdbool.h>
#include <stdint.h>

/* Fractional bits per quantity; value = raw * 2^-FRAC. */
#define FX_UNIT_FRAC 30   /* Q1.30: quaternion components, unit vectors, sines, cosines */
#define FX_ANGLE_FRAC 29  /* Q2.29: radians in (-pi, pi] (atan2, asin), rotation vectors */
#define FX_RATE_FRAC 26   /* Q5.26: rad/s, |rate| < 32 (inputs are rejected above 20) */
#define FX_ACCEL_FRAC 23  /* Q8.23: m/s^2, |a| < 256 (inputs are rejected above 20 g) */
#define FX_LENGTH_FRAC 27 /* Q4.27: m, |l| < 16 */
#define FX_TIME_FRAC 30   /* Q1.30: s, dt in [0, 2) (gaps are capped at max_gap_s = 0.1) */

typedef int32_t fx_unit_t;
typedef int32_t fx_angle_t;
typedef int32_t fx_rate_t;
typedef int32_t fx_accel_t;
typedef int32_t fx_length_t;
typedef int32_t fx_time_t;

#define FX_ONE_UNIT ((fx_unit_t)1 << FX_UNIT_FRAC)

typedef struct {
    int32_t x, y, z;
} fx_vec3_t;

/* Unit quaternion, scalar first, Q1.30. */
typedef struct {
    fx_unit_t w, x, y, z;
} fx_quat_t;

/* m * 2^e. Normalised when |m| is in [2^29, 2^30) or m == 0 (then e is FX_SCALED_ZERO_EXP):
 * 29-30 significant bits, more than float's 24, over any range a variance needs. */
typedef struct {
    int32_t m;
    int32_t e;
} fx_scaled_t;

#define FX_SCALED_ZERO_EXP (-1000)

#ifdef FX_COUNT_SATURATIONS
/* Diagnostic builds only (the fixed build's sanitized host binaries): how many results
 * fx_saturate and fx_shift64 clamped so far. The tests hold it to zero over whole sessions;
 * the product builds have no such global. Defined in fixed_point.c. */
extern uint32_t fx_saturations;
#define FX_SATURATED_() (fx_saturations++)
#else
#define FX_SATURATED_() ((void)0)
#endif

/* The helpers below are inline: the covariance and quaternion code call them per matrix
 * entry, where a call and return cost more than the work. */

static inline int32_t fx_saturate(int64_t x)
{
    if (x > INT32_MAX) {
        FX_SATURATED_();
        return INT32_MAX;
    }
    if (x < INT32_MIN) {
        FX_SATURATED_();
        return INT32_MIN;
    }
    return (int32_t)x;
}

/* floor(x / 2^s + 1/2) for s in [0, 63], without the overflow of adding the half first. */
static inline int64_t fx_round_shift(int64_t x, int s)
{
    if (s <= 0) {
        return x;
    }
    if (s >= 64) {
        return 0;
    }
    /* floor(x / 2^s) plus the first dropped bit: round half up with no x + half overflow. */
    return (x >> s) + ((x >> (s - 1)) & 1);
}

/* x * 2^s for s in [-63, 62]: rounded right shift for s < 0, saturating left shift else. */
static inline int64_t fx_shift64(int64_t x, int s)
{
    if (s <= 0) {
        return fx_round_shift(x, -s);
    }
    if (x == 0) {
        return 0;
    }
    if (s >= 63) {
        FX_SATURATED_();
        return x > 0 ? INT64_MAX : INT64_MIN;
    }
    int64_t limit = INT64_MAX >> s;
    if (x > limit) {
        FX_SATURATED_();
        return INT64_MAX;
    }
    if (x < -limit) {
        FX_SATURATED_();
        return INT64_MIN;
    }
    /* A multiplication, not <<: a left shift of a negative value is undefined in C99. */
    return x * ((int64_t)1 << s);
}

static inline int32_t fx_shift(int32_t x, int s)
{
    return fx_saturate(fx_shift64(x, s));
}

static inline int32_t fx_add(int32_t a, int32_t b)
{
    return fx_saturate((int64_t)a + b);
}

static inline int32_t fx_sub(int32_t a, int32_t b)
{
    return fx_saturate((int64_t)a - b);
}

static inline int32_t fx_neg(int32_t a)
{
    return fx_saturate(-(int64_t)a);
}

/* a * b / 2^shift, rounded, saturated: operands of fractions fa, fb give fa + fb - shift. */
static inline int32_t fx_mul(int32_t a, int32_t b, int shift)
{
    return fx_saturate(fx_round_shift((int64_t)a * b, shift));
}

/* Q1.30 product. */
static inline int32_t fx_mul_unit(int32_t a, int32_t b)
{
    return fx_saturate(fx_round_shift((int64_t)a * b, FX_UNIT_FRAC));
}

/* a * 2^frac / b rounded to nearest (ties away from zero), saturated; b != 0. Costs a 64-bit
 * division: kept off the 1 kHz path except where nothing else does. */
int32_t fx_div(int32_t a, int32_t b, int frac);

/* Leading zeros; 32 (64) for 0. */
static inline int fx_clz32(uint32_t x)
{
    if (x == 0) {
        return 32;
    }
#if defined(__GNUC__)
    return __builtin_clz(x);
#else
    int n = 0;
    while (!(x & 0x80000000u)) {
        x <<= 1;
        n++;
    }
    return n;
#endif
}

static inline int fx_clz64(uint64_t x)
{
    uint32_t high = (uint32_t)(x >> 32);
    return high != 0 ? fx_clz32(high) : 32 + fx_clz32((uint32_t)x);
}

/* Scaled scalars. */
fx_scaled_t fx_scaled_from_int64(int64_t m, int e);
fx_scaled_t fx_scaled_mul(fx_scaled_t a, fx_scaled_t b);
fx_scaled_t fx_scaled_add(fx_scaled_t a, fx_scaled_t b);
fx_scaled_t fx_scaled_neg(fx_scaled_t a);
/* The value in a Q format of frac bits, rounded, saturated. */
int32_t fx_scaled_to_q(fx_scaled_t a, int frac);
fx_scaled_t fx_scaled_from_q(int32_t raw, int frac);

/* Conversions for tests and configuration time (not the 1 kHz path): rounded to nearest,
 * saturated, NaN to 0. */
int32_t fx_from_double(double value, int frac);
double fx_to_double(int32_t raw, int frac);
fx_scaled_t fx_scaled_from_double(double value);
double fx_scaled_to_double(fx_scaled_t a);

#endif
