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

int32_t fx_saturate(int64_t x);
/* floor(x / 2^s + 1/2) for s in [0, 63], without the overflow of adding the half first. */
int64_t fx_round_shift(int64_t x, int s);
/* x * 2^s for s in [-63, 62]: rounded right shift for s < 0, saturating left shift else. */
int64_t fx_shift64(int64_t x, int s);
int32_t fx_shift(int32_t x, int s);

int32_t fx_add(int32_t a, int32_t b);
int32_t fx_sub(int32_t a, int32_t b);
int32_t fx_neg(int32_t a);
/* a * b / 2^shift, rounded, saturated: operands of fractions fa, fb give fa + fb - shift. */
int32_t fx_mul(int32_t a, int32_t b, int shift);
/* Q1.30 product. */
int32_t fx_mul_unit(int32_t a, int32_t b);
/* a * 2^frac / b rounded to nearest (ties away from zero), saturated; b != 0. Costs a 64-bit
 * division: kept off the 1 kHz path except where nothing else does. */
int32_t fx_div(int32_t a, int32_t b, int frac);

/* Leading zeros; 32 (64) for 0. */
int fx_clz32(uint32_t x);
int fx_clz64(uint64_t x);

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
