/* atan2 and asin in float, within 2.2 and 2.7 ulp of the true value (tests/test_arctangent.c
 * measures it), and several times cheaper than newlib's atan2f and asinf on the Cortex-M4F:
 * they run seven times per sample in the posture (two Euler inversions and the elbow). Both
 * the board and the host use these, so both compute identical angles from identical
 * quaternions. */
#ifndef ARMPOSE_ARCTANGENT_H
#define ARMPOSE_ARCTANGENT_H

/* atan2(y, x) in (-pi, pi], IEEE special cases as C99 Annex F: atan2(+-0, +0) = +-0,
 * atan2(+-0, -0) = +-pi, infinities by their quadrant, NaN in gives NaN. */
float arctangent2(float y, float x);
/* asin(s) for s in [-1, 1] (NaN outside). */
float arcsine(float s);

#endif
