/* Posture outputs in fixed point: the twin of posture.c, of arm_kinematics.c's elbow and
 * wrist functions and of euler_zxz.c's T^-1, with the same branch rules.
 *
 * Cost is what shapes this file. Per sample the float build takes seven arctangents and
 * nine square roots. fixed_math.c's fx_atan2 is a 30-step CORDIC, 1,170 Cortex-M3
 * instructions a call, and fx_sqrt a bit-by-bit 64-bit root, 559 (arm-none-eabi-gcc -O2,
 * counted under QEMU -icount), so here:
 *   - atan2 is one reciprocal (Newton from a linear seed, three steps) and a degree-13 odd
 *     minimax polynomial on the octant-reduced ratio, |u| <= tan(pi/8): 1.6e-10 rad of
 *     approximation error, under the Q2.29 output's half LSB (9.3e-10); 158 instructions,
 *     2.5e-9 rad from double over all int32 inputs;
 *   - square roots come from a 1/sqrt Newton iteration on a 32-bit mantissa (a 24-entry
 *     seed table, three steps), which gives sqrt(x) = x / sqrt(x) (167 instructions for
 *     the root of a 64 x 64-bit product) and, for Q_e, the 1 / cos(theta4 / 2) of the
 *     half-angle formula, without a division;
 *   - T^-1 takes l2 = atan2(2 s c, c^2 - s^2) (= 2 atan2(s, c) for any norm: both depend on
 *     s / c only), so one root of the product (x^2 + y^2)(w^2 + z^2) per inversion serves
 *     both l2 and posture.c's middle sine, where the float build takes three roots.
 * No division is left on the per-sample path (a 64-bit one is a library call on the M3).
 * fx_posture_compute: 2,850 M3 instructions; posture_compute in soft float: 23,300. */
#include "armpose/fixed/fixed_posture.h"

#include <stddef.h>

#include "armpose/fixed/fixed_math.h"

#define ONE ((int32_t)1 << 30)
#define PI_Q29 ((int32_t)1686629713)
#define HALF_PI_Q29 ((int32_t)843314857)
#define QUARTER_PI_Q31 ((int32_t)1686629713)
#define PI_Q26 ((int64_t)210828714)
#define TWO_PI_Q26 ((int64_t)421657428)
#define INVERSE_TWO_PI_Q32 ((int64_t)683565276)
#define TAN_PI_8_Q32 ((uint64_t)1779033704)
/* euler_zxz.h's ZXZ_GIMBAL_EPSILON = 1e-4, squared, in Q2.60: compared with x^2 + y^2 (and
 * w^2 + z^2) so that the test needs no root. */
#define GIMBAL_EPSILON_SQ_Q60 ((uint64_t)11529215046)

/* Reciprocal seed 48/17 - 32/17 d on d in [1/2, 1): relative error at most 1/17, so three
 * Newton steps reach 17^-8 = 1.4e-10, below the Q1.30 result's rounding. */
#define RECIPROCAL_SEED_A_Q30 ((uint32_t)3031741621u)
#define RECIPROCAL_SEED_B_Q30 ((uint32_t)2021161080u)

/* atan(u) = u + u^3 (C0 + C1 u^2 + ... + C4 u^8) on |u| <= tan(pi/8), Q31. Minimax
 * (Lawson iteration on 40,000 points) for the absolute error: 1.6e-10 rad. */
#define ATAN_C0 ((int32_t)-715827231)
#define ATAN_C1 ((int32_t)429451528)
#define ATAN_C2 ((int32_t)-305683654)
#define ATAN_C3 ((int32_t)226260718)
#define ATAN_C4 ((int32_t)-127738278)

/* fx_clz32 and fx_clz64 of fixed_point.c, where the compiler can inline them: on the M3 one
 * CLZ instruction instead of a call, several times per atan2 and root. */
static int leading_zeros32(uint32_t x)
{
#if defined(__GNUC__)
    return x != 0 ? __builtin_clz(x) : 32;
#else
    return fx_clz32(x);
#endif
}

static int leading_zeros64(uint64_t x)
{
    uint32_t high = (uint32_t)(x >> 32);
    return high != 0 ? leading_zeros32(high) : 32 + leading_zeros32((uint32_t)x);
}

/* fx_round_shift for 0 < s < 64, inlined with the constant shifts of the callers. */
static int64_t round_shift(int64_t x, int s)
{
    return (x >> s) + ((x >> (s - 1)) & 1);
}

/* The top 32 bits of x, which has bit 63 or bit 62 set, rounded (kept in 32 bits). */
static uint32_t top_word(uint64_t x)
{
    uint64_t r = (x >> 32) + ((x >> 31) & 1u);
    return r > UINT32_MAX ? UINT32_MAX : (uint32_t)r;
}

/* sqrt(a * b) for any a, b, to about 2^-30 relative. A root of the product is what every
 * caller here has: cos(theta4) from (1 - s)(1 + s), s c from (x^2 + y^2)(w^2 + z^2). */
static uint64_t root_of_product(uint64_t a, uint64_t b)
{
    if (a == 0 || b == 0) {
        return 0;
    }
    int na = leading_zeros64(a), nb = leading_zeros64(b);
    /* Both mantissas in [2^31, 2^32): their product keeps 62 bits of a * b = p 2^e. */
    uint64_t p = (uint64_t)top_word(a << na) * top_word(b << nb);
    int e = 64 - na - nb;
    if ((e & 1) != 0) {
        p >>= 1;
        e++;
    }
    /* p = x 2^-n with x in [2^62, 2^64): n even keeps the root's exponent whole. */
    int n = leading_zeros64(p) & ~1;
    uint32_t m = top_word(p << n);
    /* sqrt(m 2^32) = m / sqrt(m / 2^32) = m y / 2^30. */
    uint64_t root = (uint64_t)m * fx_rsqrt_mantissa(m);
    int shift = e / 2 - n / 2 - 30;
    if (shift >= 0) {
        return root << shift;
    }
    return ((root >> (-shift - 1)) + 1u) >> 1;
}

/* 1/d in Q1.30 for d = den / 2^32 in [1/2, 1). */
static uint32_t reciprocal(uint32_t den)
{
    uint32_t r = RECIPROCAL_SEED_A_Q30 - (uint32_t)(((uint64_t)RECIPROCAL_SEED_B_Q30 * den) >> 32);
    for (int i = 0; i < 3; i++) {
        /* r' = r (2 - d r): d r in Q2.62, so 2 is 2^63; the correction, within 1/17 of 1
         * from the first step on, in Q1.31 fits 32 bits. */
        uint32_t correction = (uint32_t)((((uint64_t)1 << 63) - (uint64_t)den * r) >> 31);
        r = (uint32_t)(((uint64_t)r * correction + ((uint64_t)1 << 30)) >> 31);
    }
    return r;
}

static int32_t multiply_q31(int32_t a, int32_t b)
{
    return (int32_t)(((int64_t)a * b + ((int64_t)1 << 30)) >> 31);
}

/* atan(l / h) in Q0.31, [0, pi/4], for 0 <= l <= h with h in [2^31, 2^32). */
static int32_t octant_arctangent(uint32_t l, uint32_t h)
{
    /* u = l / h, or above tan(pi/8) u = (l - h) / (l + h) with atan(l / h) = pi/4 + atan(u):
     * one reciprocal serves both ranges and |u| <= tan(pi/8) in each, so the numerator fits
     * 31 bits beside a denominator in [2^31, 2^32). */
    int32_t base = 0;
    int32_t numerator;
    uint32_t denominator;
    if (((uint64_t)l << 32) > TAN_PI_8_Q32 * h) {
        denominator = (uint32_t)(((uint64_t)l + h) >> 1);
        numerator = (int32_t)(((int64_t)l - (int64_t)h) / 2);
        if (denominator < ((uint32_t)1 << 31)) {
            denominator <<= 1;
            numerator *= 2;
        }
        base = QUARTER_PI_Q31;
    } else {
        denominator = h;
        numerator = (int32_t)l;
    }
    /* numerator / denominator = numerator (2^32 / denominator) / 2^32, in Q0.31. */
    int32_t u =
        (int32_t)(((int64_t)numerator * reciprocal(denominator) + ((int64_t)1 << 30)) >> 31);
    int32_t u2 = multiply_q31(u, u);
    int32_t p = ATAN_C4;
    p = ATAN_C3 + multiply_q31(p, u2);
    p = ATAN_C2 + multiply_q31(p, u2);
    p = ATAN_C1 + multiply_q31(p, u2);
    p = ATAN_C0 + multiply_q31(p, u2);
    return base + u + multiply_q31(multiply_q31(u, u2), p);
}

/* The octant's angle in Q0.31 to the full circle in Q2.29, (-pi, pi]. */
static int32_t unfold_octant(int32_t octant, bool steep, bool negative_x, bool negative_y)
{
    int32_t angle = (octant + 2) >> 2;
    if (steep) {
        angle = HALF_PI_Q29 - angle;
    }
    if (negative_x) {
        angle = PI_Q29 - angle;
    }
    if (negative_y) {
        angle = -angle;
        /* A y too small against x to show in 32 bits still says which side of the cut. */
        if (angle == -PI_Q29) {
            angle = -PI_Q29 + 1;
        }
    }
    return angle;
}

/* atan2(y, x) in Q2.29, (-pi, pi], 0 for (0, 0); y and x in one common format: the contract
 * of fx_atan2. Within 2.5e-9 rad (tests/test_fixed_posture.c). */
static int32_t atan2_q29(int32_t y, int32_t x)
{
    uint32_t ay = y < 0 ? (uint32_t)0 - (uint32_t)y : (uint32_t)y;
    uint32_t ax = x < 0 ? (uint32_t)0 - (uint32_t)x : (uint32_t)x;
    uint32_t hi = ay > ax ? ay : ax, lo = ay > ax ? ax : ay;
    if (hi == 0) {
        return 0;
    }
    int n = leading_zeros32(hi);
    return unfold_octant(octant_arctangent(lo << n, hi << n), ay > ax, x < 0, y < 0);
}

/* The same on int64, for the Q2.60 sums of squares of T^-1's middle angle. */
static int32_t atan2_q29_wide(int64_t y, int64_t x)
{
    uint64_t ay = y < 0 ? (uint64_t)0 - (uint64_t)y : (uint64_t)y;
    uint64_t ax = x < 0 ? (uint64_t)0 - (uint64_t)x : (uint64_t)x;
    uint64_t hi = ay > ax ? ay : ax, lo = ay > ax ? ax : ay;
    if (hi == 0) {
        return 0;
    }
    /* 32 bits of each: the angle's absolute error from dropping the rest is 2^-32. */
    int n = leading_zeros64(hi);
    uint32_t h = (uint32_t)((hi << n) >> 32);
    uint32_t l = (uint32_t)((lo << n) >> 32);
    return unfold_octant(octant_arctangent(l, h), ay > ax, x < 0, y < 0);
}

static uint64_t square(int32_t v)
{
    return (uint64_t)((int64_t)v * v);
}

/* cos(theta4) in Q1.30 from the sine, >= 0 on the arcsine branch. (1 - s)(1 + s) keeps the
 * digits that 1 - s^2 loses near full extension, where theta4 is steepest. */
static fx_unit_t elbow_cosine(fx_unit_t sine)
{
    return (fx_unit_t)root_of_product((uint64_t)((int64_t)ONE - sine),
                                      (uint64_t)((int64_t)ONE + sine));
}

static fx_unit_t clamp_unit(fx_unit_t v)
{
    return v > ONE ? ONE : (v < -ONE ? -ONE : v);
}

void fx_arm_geometry_init(fx_arm_geometry_t *arm, float upper_arm_m, float forearm_m)
{
    arm->upper_arm = fx_from_double((double)upper_arm_m, FX_LENGTH_FRAC);
    arm->forearm = fx_from_double((double)forearm_m, FX_LENGTH_FRAC);
    arm->reach_offset =
        (int64_t)arm->upper_arm * arm->upper_arm + (int64_t)arm->forearm * arm->forearm;
    /* From the lengths as stored, so that the reach test below and the sine agree. */
    arm->inverse_two_lu_lf =
        fx_scaled_from_double(1.0 / (2.0 * fx_to_double(arm->upper_arm, FX_LENGTH_FRAC) *
                                     fx_to_double(arm->forearm, FX_LENGTH_FRAC)));
}

fx_unit_t fx_arm_elbow_sine(const fx_arm_geometry_t *arm, fx_vec3_t wrist, bool *out_of_reach)
{
    /* |w|^2 in Q8.54 exactly: three squares of int32 stay below 2^64. */
    uint64_t reach_sq = square(wrist.x) + square(wrist.y) + square(wrist.z);
    int64_t two_lu_lf = 2 * (int64_t)arm->upper_arm * arm->forearm;
    /* Out of reach is decided exactly, on |w|^2 against (lu +- lf)^2 of the stored lengths,
     * so a wrist at the boundary gives exactly +-1 without the flag. */
    if (reach_sq >= (uint64_t)(arm->reach_offset + two_lu_lf)) {
        *out_of_reach = reach_sq > (uint64_t)(arm->reach_offset + two_lu_lf);
        return ONE;
    }
    if (reach_sq <= (uint64_t)(arm->reach_offset - two_lu_lf)) {
        *out_of_reach = reach_sq < (uint64_t)(arm->reach_offset - two_lu_lf);
        return -ONE;
    }
    *out_of_reach = false;
    /* |difference| < 2 lu lf < 2^59 here; 33 bits of it times the 30-bit mantissa of
     * 1 / (2 lu lf) fit int64. s = difference 2^-54 m 2^e, in Q1.30. */
    int64_t difference = (int64_t)reach_sq - arm->reach_offset;
    uint64_t magnitude = difference < 0 ? (uint64_t)0 - (uint64_t)difference : (uint64_t)difference;
    int drop = 64 - leading_zeros64(magnitude) - 33;
    if (drop < 0) {
        drop = 0;
    }
    int64_t product = fx_round_shift(difference, drop) * arm->inverse_two_lu_lf.m;
    int64_t sine = fx_shift64(product, arm->inverse_two_lu_lf.e - 24 + drop);
    /* Inside the reach the true sine is within +-1; rounding may step one LSB past. */
    return sine > ONE ? ONE : (sine < -ONE ? -ONE : (fx_unit_t)sine);
}

fx_vec3_t fx_arm_wrist_in_upper_arm(const fx_arm_geometry_t *arm, fx_unit_t elbow_sine)
{
    fx_unit_t sine = clamp_unit(elbow_sine);
    fx_unit_t cosine = elbow_cosine(sine);
    return (fx_vec3_t){fx_mul_unit(arm->forearm, cosine), 0,
                       fx_sub(fx_neg(arm->upper_arm), fx_mul_unit(arm->forearm, sine))};
}

static fx_quat_t elbow_quat(fx_unit_t sine, fx_unit_t cosine)
{
    /* cos(t/2) = sqrt(h), sin(t/2) = (s/2) / sqrt(h), h = (1 + cos t) / 2 in [1/2, 1]: one
     * 1/sqrt(h) gives both. h as a Q0.32 mantissa, 1 itself one LSB short. */
    uint64_t h = ((uint64_t)((int64_t)ONE + cosine)) << 1;
    uint32_t m = h > UINT32_MAX ? UINT32_MAX : (uint32_t)h;
    uint32_t inverse_root = fx_rsqrt_mantissa(m);
    uint64_t half_cosine = ((uint64_t)m * inverse_root + ((uint64_t)1 << 31)) >> 32;
    int64_t half_sine = round_shift((int64_t)sine * inverse_root, 31);
    return (fx_quat_t){(fx_unit_t)half_cosine, 0, (fx_unit_t)half_sine, 0};
}

fx_quat_t fx_arm_elbow_quat_from_sine(fx_unit_t elbow_sine)
{
    fx_unit_t sine = clamp_unit(elbow_sine);
    return elbow_quat(sine, elbow_cosine(sine));
}

/* euler_zxz.c's nearest_turn: angle plus the whole turns that bring it within half a turn
 * of the reference. Q5.26 in int64: |reference - angle| < 2^32 for any int32 reference. */
static int64_t nearest_turn(int64_t angle, int64_t reference)
{
    int64_t difference = reference - angle;
    if (difference < PI_Q26 && difference > -PI_Q26) {
        return angle;
    }
    /* difference / 2 pi by the reciprocal, Q26 * Q32 = Q58: below 2^62. */
    int64_t turns = round_shift(difference * INVERSE_TWO_PI_Q32, 58);
    return angle + turns * TWO_PI_Q26;
}

/* Whole turns back inside +-FX_POSTURE_ANGLE_LIMIT instead of saturating int32. */
static int32_t within_limit(int64_t angle)
{
    while (angle > FX_POSTURE_ANGLE_LIMIT) {
        angle -= TWO_PI_Q26;
    }
    while (angle < -(int64_t)FX_POSTURE_ANGLE_LIMIT) {
        angle += TWO_PI_Q26;
    }
    return (int32_t)angle;
}

static int64_t squared_distance(const int64_t a[3], const int64_t b[3])
{
    /* Each term within half a turn (plus rounding) after nearest_turn: 32-bit differences,
     * below 2^57 squared and summed. */
    int32_t d0 = (int32_t)(a[0] - b[0]), d1 = (int32_t)(a[1] - b[1]), d2 = (int32_t)(a[2] - b[2]);
    return (int64_t)d0 * d0 + (int64_t)d1 * d1 + (int64_t)d2 * d2;
}

/* T^-1 with, in *middle_sine, |sin(l2)| = 2 sqrt((x^2 + y^2)(w^2 + z^2)) in Q1.30. */
static bool zxz_inverse(fx_quat_t q, const int32_t previous[3], int32_t angles[3],
                        fx_unit_t *middle_sine)
{
    uint64_t s2 = square(q.x) + square(q.y);
    uint64_t c2 = square(q.w) + square(q.z);
    uint64_t sc = root_of_product(s2, c2); /* Q2.60 */
    uint64_t sine = (sc + ((uint64_t)1 << 28)) >> 29;
    *middle_sine = sine > INT32_MAX ? INT32_MAX : (fx_unit_t)sine;

    /* Copied first: previous may be the array written below. */
    int64_t reference[3] = {0, 0, 0};
    if (previous != NULL) {
        reference[0] = previous[0];
        reference[1] = previous[1];
        reference[2] = previous[2];
    }
    /* l2 = atan2(2 s c, c^2 - s^2) in [0, pi]; halves of both keep them in int64. */
    int64_t l2 = round_shift(
        atan2_q29_wide((int64_t)(sc >> 1), ((int64_t)(c2 >> 1) - (int64_t)(s2 >> 1)) >> 1), 3);
    int64_t l1 = reference[0];
    int64_t l3;
    bool gimbal = true;
    /* The float build's tests s < epsilon, c < epsilon, on the squares. 2 atan2 in Q5.26 is
     * the Q2.29 angle shifted by 2; l1 + l3 = atan2(z, w) + atan2(y, x) by 3. */
    if (s2 < GIMBAL_EPSILON_SQ_Q60) {
        l3 = round_shift(atan2_q29(q.z, q.w), 2) - l1;
    } else if (c2 < GIMBAL_EPSILON_SQ_Q60) {
        l3 = l1 - round_shift(atan2_q29(q.y, q.x), 2);
    } else {
        int64_t half_sum = atan2_q29(q.z, q.w);
        int64_t half_difference = atan2_q29(q.y, q.x);
        l1 = round_shift(half_sum + half_difference, 3);
        l3 = round_shift(half_sum - half_difference, 3);
        gimbal = false;
    }
    /* l2 is shifted by turns only with history, so the default branch stays in [0, pi]. */
    int64_t best[3] = {nearest_turn(l1, reference[0]),
                       previous != NULL ? nearest_turn(l2, reference[1]) : l2,
                       nearest_turn(l3, reference[2])};
    if (previous != NULL && !gimbal) {
        int64_t flipped[3] = {nearest_turn(l1 + PI_Q26, reference[0]),
                              nearest_turn(-l2, reference[1]),
                              nearest_turn(l3 + PI_Q26, reference[2])};
        if (squared_distance(flipped, reference) < squared_distance(best, reference)) {
            best[0] = flipped[0];
            best[1] = flipped[1];
            best[2] = flipped[2];
        }
    }
    angles[0] = within_limit(best[0]);
    angles[1] = within_limit(best[1]);
    angles[2] = within_limit(best[2]);
    return gimbal;
}

bool fx_zxz_from_quat(fx_quat_t q, const int32_t previous[3], int32_t angles[3])
{
    fx_unit_t middle_sine;
    return zxz_inverse(q, previous, angles, &middle_sine);
}

static int32_t saturate(int64_t x)
{
    return x > INT32_MAX ? INT32_MAX : (x < INT32_MIN ? INT32_MIN : (int32_t)x);
}

/* Quaternion products here rather than fx_quat_multiply: the same Q4.58 sums (four of
 * them stay below 2^62 for any int32 components), but each product truncated inline, one
 * rounding per component. fx_quat_multiply's out-of-line rounding of every product costs
 * ~760 M3 instructions a call, this ~150; truncation at 2^-58 is far below the 2^-30 of
 * the result. */
static int64_t product58(int32_t a, int32_t b)
{
    return ((int64_t)a * b) >> 2;
}

static fx_unit_t narrow58(int64_t x)
{
    return saturate(round_shift(x, 28));
}

/* Q_s Q_e with Q_e = [w 0 y 0]: two products per component, each below 2^61 for Q_e's
 * components (<= 1), summed at full precision. */
static fx_quat_t multiply_by_elbow(fx_quat_t p, fx_quat_t e)
{
    return (fx_quat_t){
        saturate(round_shift((int64_t)p.w * e.w - (int64_t)p.y * e.y, 30)),
        saturate(round_shift((int64_t)p.x * e.w - (int64_t)p.z * e.y, 30)),
        saturate(round_shift((int64_t)p.w * e.y + (int64_t)p.y * e.w, 30)),
        saturate(round_shift((int64_t)p.z * e.w + (int64_t)p.x * e.y, 30)),
    };
}

/* a^-1 q = conj(a) q for a unit a, the conjugate folded into the signs. */
static fx_quat_t multiply_conjugate(fx_quat_t a, fx_quat_t q)
{
    return (fx_quat_t){
        narrow58(product58(a.w, q.w) + product58(a.x, q.x) + product58(a.y, q.y) +
                 product58(a.z, q.z)),
        narrow58(product58(a.w, q.x) - product58(a.x, q.w) - product58(a.y, q.z) +
                 product58(a.z, q.y)),
        narrow58(product58(a.w, q.y) + product58(a.x, q.z) - product58(a.y, q.w) -
                 product58(a.z, q.x)),
        narrow58(product58(a.w, q.z) - product58(a.x, q.y) + product58(a.y, q.x) -
                 product58(a.z, q.w)),
    };
}

static int64_t dot58(fx_quat_t a, fx_quat_t b)
{
    return product58(a.w, b.w) + product58(a.x, b.x) + product58(a.y, b.y) + product58(a.z, b.z);
}

void fx_posture_compute(fx_posture_t *posture, fx_quat_t qs, fx_unit_t elbow_sine, fx_quat_t hand,
                        const fx_posture_t *previous, fx_unit_t gimbal_sine)
{
    fx_unit_t sine = clamp_unit(elbow_sine);
    fx_unit_t cosine = elbow_cosine(sine);
    /* theta4 = asin(s) = atan2(s, cos) with the cosine already in hand. */
    int32_t theta4 = (int32_t)round_shift(atan2_q29(sine, cosine), 3);
    fx_quat_t qe = elbow_quat(sine, cosine);
    fx_quat_t qw = multiply_conjugate(multiply_by_elbow(qs, qe), hand);
    /* The robot's hand quaternion may come with either sign; keep Q_w's continuous. */
    if (previous != NULL && dot58(qw, previous->qw) < 0) {
        qw = (fx_quat_t){fx_neg(qw.w), fx_neg(qw.x), fx_neg(qw.y), fx_neg(qw.z)};
    }
    fx_unit_t shoulder_sine, wrist_sine;
    bool lock_shoulder = zxz_inverse(qs, previous != NULL ? &previous->theta[0] : NULL,
                                     &posture->theta[0], &shoulder_sine);
    bool lock_wrist = zxz_inverse(qw, previous != NULL ? &previous->theta[4] : NULL,
                                  &posture->theta[4], &wrist_sine);
    posture->theta[3] = theta4;
    posture->qs = qs;
    posture->qe = qe;
    posture->qw = qw;
    posture->gimbal_shoulder = lock_shoulder || shoulder_sine < gimbal_sine;
    posture->gimbal_wrist = lock_wrist || wrist_sine < gimbal_sine;
}
