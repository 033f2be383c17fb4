#include "armpose/fixed/fixed_point.h"

#include <math.h>

/* C99 6.5.7p5 leaves >> of a negative value to the implementation: every rounding below
 * relies on it being arithmetic (GCC, Clang, IAR and Arm Compiler document it so). */
typedef char fx_requires_arithmetic_shift[((-1 >> 1) == -1 && ((int64_t)-1 >> 1) == -1) ? 1 : -1];

#ifdef FX_COUNT_SATURATIONS
/* The counter fixed_point.h's inline helpers increment (diagnostic builds only). */
uint32_t fx_saturations;
#endif

int32_t fx_div(int32_t a, int32_t b, int frac)
{
    if (b == 0) {
        return a >= 0 ? INT32_MAX : INT32_MIN;
    }
    int64_t num = fx_shift64(a, frac);
    int64_t half = (b > 0 ? (int64_t)b : -(int64_t)b) / 2;
    /* C99 division truncates toward zero: move the numerator half a divisor away from zero
     * first. */
    int64_t q = (num >= 0 ? num + half : num - half) / b;
    return fx_saturate(q);
}

static const fx_scaled_t SCALED_ZERO = {0, FX_SCALED_ZERO_EXP};

fx_scaled_t fx_scaled_from_int64(int64_t m, int e)
{
    if (m == 0) {
        return SCALED_ZERO;
    }
    uint64_t magnitude = m > 0 ? (uint64_t)m : (uint64_t)0 - (uint64_t)m;
    int shift = (64 - fx_clz64(magnitude)) - 30;
    if (shift <= 0) {
        /* At most 30 bits: an exact shift up in 32 bits (the covariance's per-row scalars
         * and corrections come through here, so it skips fx_shift64's general checks). */
        return (fx_scaled_t){(int32_t)m * ((int32_t)1 << -shift), (int32_t)(e + shift)};
    }
    /* floor(m / 2^shift + 1/2); |m| < 2^62 leaves room for the half. */
    int64_t r = magnitude < ((uint64_t)1 << 62) ? (m + ((int64_t)1 << (shift - 1))) >> shift
                                                : fx_round_shift(m, shift);
    e += shift;
    /* Rounding up can carry into bit 30; 2^30 halves exactly. */
    if (r >= ((int64_t)1 << 30) || r <= -((int64_t)1 << 30)) {
        r /= 2;
        e++;
    }
    return (fx_scaled_t){(int32_t)r, (int32_t)e};
}

fx_scaled_t fx_scaled_mul(fx_scaled_t a, fx_scaled_t b)
{
    if (a.m == 0 || b.m == 0) {
        return SCALED_ZERO;
    }
    return fx_scaled_from_int64((int64_t)a.m * b.m, a.e + b.e);
}

fx_scaled_t fx_scaled_add(fx_scaled_t a, fx_scaled_t b)
{
    if (b.m == 0) {
        return a;
    }
    if (a.m == 0) {
        return b;
    }
    if (a.e < b.e) {
        fx_scaled_t t = a;
        a = b;
        b = t;
    }
    int d = a.e - b.e;
    if (d > 62) {
        return a;
    }
    /* 30 guard bits below a's mantissa keep b's contribution to the final rounding. */
    int64_t sum =
        (int64_t)a.m * ((int64_t)1 << 30) + fx_round_shift((int64_t)b.m * ((int64_t)1 << 30), d);
    return fx_scaled_from_int64(sum, a.e - 30);
}

fx_scaled_t fx_scaled_neg(fx_scaled_t a)
{
    return (fx_scaled_t){-a.m, a.e};
}

int32_t fx_scaled_to_q(fx_scaled_t a, int frac)
{
    if (a.m == 0) {
        return 0;
    }
    int s = a.e + frac;
    if (s < -64) {
        s = -64;
    }
    return fx_saturate(fx_shift64(a.m, s));
}

fx_scaled_t fx_scaled_from_q(int32_t raw, int frac)
{
    return fx_scaled_from_int64(raw, -frac);
}

int32_t fx_from_double(double value, int frac)
{
    double v = floor(ldexp(value, frac) + 0.5);
    if (!(v == v)) {
        return 0;
    }
    if (v >= 2147483647.0) {
        return INT32_MAX;
    }
    if (v <= -2147483648.0) {
        return INT32_MIN;
    }
    return (int32_t)v;
}

double fx_to_double(int32_t raw, int frac)
{
    return ldexp((double)raw, -frac);
}

fx_scaled_t fx_scaled_from_double(double value)
{
    if (!(value == value) || value == 0.0) {
        return SCALED_ZERO;
    }
    int e;
    double f = frexp(value, &e);
    int64_t m = (int64_t)floor(ldexp(f, 30) + 0.5);
    return fx_scaled_from_int64(m, e - 30);
}

double fx_scaled_to_double(fx_scaled_t a)
{
    return a.m == 0 ? 0.0 : ldexp((double)a.m, a.e);
}
