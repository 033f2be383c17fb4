/* One reduction, one division, one polynomial:
 *   t = min(|x|, |y|) / max(|x|, |y|) in [0, 1];
 *   above tan(pi/8), atan(t) = pi/4 + atan(u) with u = (t - 1) / (t + 1), computed as
 *   (lo - hi) / (lo + hi) so that one division serves both ranges; |u| <= tan(pi/8);
 *   atan(u) = u - u^3/3 + u^5/5 - ... to u^15/15: the first term left out, u^17/17, is below
 *   1.9e-8 at tan(pi/8), under a tenth of an ulp of pi/4;
 *   then the octant by pi/2 -+ a or pi - a, with the constants split in two floats (a float
 *   pi alone is 8.7e-8 off, most of an ulp). */
#include "armpose/arctangent.h"

#include <math.h>

#define TAN_PI_8 0.41421356237309503f
#define PI_HI 3.14159274101257324f /* float nearest pi */
#define PI_LO (-8.74227766e-8f)    /* pi - PI_HI */
#define HALF_PI_HI 1.57079637050628662f
#define HALF_PI_LO (-4.37113883e-8f)
#define QUARTER_PI_HI 0.785398185253143311f
#define QUARTER_PI_LO (-2.18556941e-8f)

static float atan_series(float u)
{
    float u2 = u * u;
    float p = -1.0f / 15.0f;
    p = p * u2 + 1.0f / 13.0f;
    p = p * u2 - 1.0f / 11.0f;
    p = p * u2 + 1.0f / 9.0f;
    p = p * u2 - 1.0f / 7.0f;
    p = p * u2 + 1.0f / 5.0f;
    p = p * u2 - 1.0f / 3.0f;
    return u + u * u2 * p;
}

float arctangent2(float y, float x)
{
    float ax = fabsf(x);
    float ay = fabsf(y);
    if (isnan(x) || isnan(y)) {
        return x + y;
    }
    /* Compares, not fmaxf/fminf: those are library calls on the Cortex-M4F. */
    float hi = ay > ax ? ay : ax;
    float lo = ay > ax ? ax : ay;
    if (hi > 0x1p100f && !isinf(hi)) {
        /* lo + hi below must not overflow; a power of two scales exactly. */
        hi *= 0x1p-100f;
        lo *= 0x1p-100f;
    }
    float a;
    if (hi == 0.0f) {
        a = 0.0f;
    } else if (isinf(hi)) {
        a = isinf(lo) ? QUARTER_PI_HI : 0.0f;
    } else if (lo > TAN_PI_8 * hi) {
        a = QUARTER_PI_HI + (atan_series((lo - hi) / (lo + hi)) + QUARTER_PI_LO);
    } else {
        a = atan_series(lo / hi);
    }
    /* The octant from a = atan(lo / hi) in [0, pi/4], each in one step from a constant, so
     * the axes (a = 0) give the float nearest pi/2 or pi exactly. */
    if (ay > ax) {
        a = signbit(x) ? HALF_PI_HI + (a + HALF_PI_LO) : HALF_PI_HI - (a - HALF_PI_LO);
    } else if (signbit(x)) {
        a = PI_HI - (a - PI_LO);
    }
    return copysignf(a, y);
}

float arcsine(float s)
{
    if (!(fabsf(s) <= 1.0f)) {
        return NAN;
    }
    /* (1 - s)(1 + s) keeps the digits that 1 - s^2 would lose near |s| = 1. */
    return arctangent2(s, sqrtf((1.0f - s) * (1.0f + s)));
}
