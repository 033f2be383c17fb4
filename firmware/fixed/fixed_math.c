#include "armpose/fixed/fixed_math.h"

#define ONE ((int32_t)1 << 30)
#define HALF ((int32_t)1 << 29)
#define PI_Q29 ((int32_t)1686629713)
#define HALF_PI_Q29 ((int32_t)843314857)
#define LN2_Q30 ((int64_t)744261118)
#define CORDIC_STEPS 30

/* atan(2^-i) in Q1.30, rounded. */
static const int32_t ATAN_TABLE[CORDIC_STEPS] = {
    843314857, 497837829, 263043837, 133525159, 67021687, 33543516, 16775851, 8388437,
    4194283,   2097149,   1048576,   524288,    262144,   131072,   65536,    32768,
    16384,     8192,      4096,      2048,      1024,     512,      256,      128,
    64,        32,        16,        8,         4,        2,
};
/* 1 / prod sqrt(1 + 2^-2i) over the steps, Q1.30: the start of rotation mode, so that the
 * CORDIC gain leaves a unit vector. */
#define CORDIC_INVERSE_GAIN ((int32_t)652032874)

/* 1 / sqrt(1 + (i + 1/2) / 16) in Q0.31: the seed of the Newton iteration on [1, 4), good
 * to 2^-6, so three steps (2^-11, 2^-22, 2^-43) reach the rounding floor. */
static const uint32_t RSQRT_SEED[48] = {
    2114695713u, 2053387115u, 1997119227u, 1945237133u, 1897199172u, 1852552937u, 1810917218u,
    1771968208u, 1735428857u, 1701060526u, 1668656406u, 1638036256u, 1609042172u, 1581535151u,
    1555392273u, 1530504391u, 1506774204u, 1484114654u, 1462447584u, 1441702596u, 1421816090u,
    1402730445u, 1384393311u, 1366757007u, 1349778000u, 1333416450u, 1317635818u, 1302402522u,
    1287685637u, 1273456629u, 1259689126u, 1246358707u, 1233442724u, 1220920139u, 1208771378u,
    1196978204u, 1185523604u, 1174391680u, 1163567563u, 1153037323u, 1142787899u, 1132807028u,
    1123083182u, 1113605518u, 1104363818u, 1095348453u, 1086550331u, 1077960865u,
};

/* v / 2^i rounded (half up): truncating shifts bias each CORDIC step the same way, and
 * 30 steps of it cost 4 bits of the angle. */
static int32_t cordic_shift(int32_t v, int i)
{
    return i == 0 ? v : (int32_t)(((int64_t)v + ((int64_t)1 << (i - 1))) >> i);
}

/* 2^15 / sqrt(x) at the midpoints of x in [(i + 8) / 32, (i + 9) / 32): within 3.0% on
 * [1/4, 1), so three Newton steps (3.0e-2, 1.4e-3, 2.8e-6, 1.2e-11) reach the rounding. */
static const uint16_t RSQRT_SEED_Q15[24] = {
    63579, 60140, 57205, 54661, 52429, 50450, 48679, 47082, 45633, 44310, 43096, 41977,
    40940, 39977, 39078, 38238, 37449, 36708, 36008, 35347, 34722, 34128, 33564, 33027,
};

uint32_t fx_rsqrt_mantissa(uint32_t m)
{
    uint32_t y = (uint32_t)RSQRT_SEED_Q15[(m >> 27) - 8u] << 15;
    for (int i = 0; i < 3; i++) {
        /* y' = y (3 - x y^2) / 2 with y^2 and x y^2 in Q2.29: y <= 2 keeps y^2 <= 2^31. */
        uint32_t y2 = (uint32_t)(((uint64_t)y * y + ((uint64_t)1 << 30)) >> 31);
        uint32_t xy2 = (uint32_t)(((uint64_t)m * y2 + ((uint64_t)1 << 31)) >> 32);
        uint32_t factor = ((uint32_t)3 << 29) - xy2;
        y = (uint32_t)(((uint64_t)y * factor + ((uint64_t)1 << 29)) >> 30);
    }
    return y;
}

uint32_t fx_isqrt64(uint64_t x)
{
    if (x < 2) {
        return (uint32_t)x;
    }
    /* x = m 2^-n with m in [2^62, 2^64) and n even; sqrt(m) = t y / 2^30 from the top word
     * t of m and y = 1/sqrt(t / 2^32), within a few units of the root; then exact. */
    int n = fx_clz64(x) & ~1;
    uint32_t t = (uint32_t)((x << n) >> 32);
    uint64_t r = (((uint64_t)t * fx_rsqrt_mantissa(t)) >> 30) >> (n / 2);
    if (r > UINT32_MAX) {
        r = UINT32_MAX;
    }
    while (r * r > x) {
        r--;
    }
    /* (r + 1)^2 <= x, without the overflow of (2^32)^2. */
    while (r < UINT32_MAX && x - r * r >= 2 * r + 1) {
        r++;
    }
    return (uint32_t)r;
}

uint32_t fx_sqrt_round64(uint64_t x)
{
    uint64_t r = fx_isqrt64(x);
    /* (r + 1/2)^2 = r^2 + r + 1/4: round up when x - r^2 > r. */
    if (x - r * r > r) {
        r++;
    }
    return r > UINT32_MAX ? UINT32_MAX : (uint32_t)r;
}

int32_t fx_sqrt(int32_t x, int frac)
{
    if (x <= 0) {
        return 0;
    }
    return fx_saturate((int64_t)fx_sqrt_round64((uint64_t)x << frac));
}

fx_scaled_t fx_rsqrt(fx_scaled_t x)
{
    if (x.m <= 0) {
        return (fx_scaled_t){0, FX_SCALED_ZERO_EXP};
    }
    /* x = X * 2^t with X in [1, 4) (Q1.30 in a uint32) and t even: 1/sqrt(x) = X^-1/2 2^-t/2. */
    bool odd = (x.e % 2) != 0;
    uint64_t big_x = (uint64_t)(uint32_t)x.m << (odd ? 1 : 2);
    int t = odd ? x.e + 29 : x.e + 28;
    uint64_t y = RSQRT_SEED[(big_x >> 26) - 16];
    for (int i = 0; i < 3; i++) {
        /* y' = y (3 - X y^2) / 2, y in Q0.31. */
        uint64_t y2 = (y * y + ((uint64_t)1 << 30)) >> 31;
        uint64_t xy2 = (big_x * y2 + ((uint64_t)1 << 30)) >> 31;
        uint64_t three = (uint64_t)3 << 30;
        uint64_t factor = xy2 < three ? three - xy2 : 0;
        y = (y * factor + ((uint64_t)1 << 30)) >> 31;
    }
    return fx_scaled_from_int64((int64_t)y, -31 - t / 2);
}

fx_angle_t fx_atan2(int32_t y, int32_t x)
{
    if (y == 0) {
        return x >= 0 ? 0 : PI_Q29;
    }
    if (x == 0) {
        return y > 0 ? HALF_PI_Q29 : -HALF_PI_Q29;
    }
    int64_t xx = x, yy = y;
    int32_t offset = 0;
    if (xx < 0) {
        /* Half a turn into the right half-plane, where vectoring converges. */
        xx = -xx;
        yy = -yy;
        offset = y > 0 ? PI_Q29 : -PI_Q29;
    }
    uint64_t big = (uint64_t)(xx > (yy < 0 ? -yy : yy) ? xx : (yy < 0 ? -yy : yy));
    /* Largest component in [2^28, 2^29): the CORDIC gain (1.65) times sqrt 2 stays in int32,
     * and the angle resolution does not depend on the input scale. */
    int shift = 29 - (64 - fx_clz64(big));
    int32_t cx = (int32_t)fx_shift64(xx, shift);
    int32_t cy = (int32_t)fx_shift64(yy, shift);
    int32_t z = 0;
    for (int i = 0; i < CORDIC_STEPS; i++) {
        int32_t nx;
        int32_t dx = cordic_shift(cy, i), dy = cordic_shift(cx, i);
        if (cy > 0) {
            nx = cx + dx;
            cy = cy - dy;
            z += ATAN_TABLE[i];
        } else {
            nx = cx - dx;
            cy = cy + dy;
            z -= ATAN_TABLE[i];
        }
        cx = nx;
    }
    int32_t angle = (int32_t)fx_round_shift(z, 1) + offset;
    /* Keep (-pi, pi]: the offset side of the cut can overshoot by the last step's residue. */
    if (angle > PI_Q29) {
        angle = PI_Q29;
    } else if (angle <= -PI_Q29) {
        angle = y > 0 ? PI_Q29 : -PI_Q29 + 1;
    }
    return angle;
}

fx_angle_t fx_asin(fx_unit_t s)
{
    if (s > ONE) {
        s = ONE;
    } else if (s < -ONE) {
        s = -ONE;
    }
    /* sqrt((1 - s)(1 + s)) from an exact Q2.60 product: 1 - s^2 would cancel near |s| = 1,
     * where the arcsine is steepest. */
    uint64_t c2 = (uint64_t)((int64_t)ONE - s) * (uint64_t)((int64_t)ONE + s);
    int32_t c = (int32_t)fx_sqrt_round64(c2);
    return fx_atan2(s, c);
}

void fx_sincos(fx_angle_t angle, fx_unit_t *sine, fx_unit_t *cosine)
{
    int32_t a = angle;
    bool negate = false;
    if (a > HALF_PI_Q29) {
        a -= PI_Q29;
        negate = true;
    } else if (a < -HALF_PI_Q29) {
        a += PI_Q29;
        negate = true;
    }
    int32_t z = a * 2; /* Q1.30, |a| <= pi/2 */
    int32_t cx = CORDIC_INVERSE_GAIN, cy = 0;
    for (int i = 0; i < CORDIC_STEPS; i++) {
        int32_t nx;
        int32_t dx = cordic_shift(cy, i), dy = cordic_shift(cx, i);
        if (z >= 0) {
            nx = cx - dx;
            cy = cy + dy;
            z -= ATAN_TABLE[i];
        } else {
            nx = cx + dx;
            cy = cy - dy;
            z += ATAN_TABLE[i];
        }
        cx = nx;
    }
    *sine = negate ? -cy : cy;
    *cosine = negate ? -cx : cx;
}

fx_unit_t fx_exp_neg(int32_t x_q26)
{
    if (x_q26 <= 0) {
        return ONE;
    }
    /* exp(-x) = 2^-k exp(-r), r = x - k ln 2 in [0, ln 2): Taylor to r^12 (r^13/13! < 2^-40),
     * nested as 1 - r (1 - r/2 (1 - r/3 (...))). */
    int64_t x = (int64_t)x_q26 * 16;
    int64_t k = x / LN2_Q30;
    if (k >= 32) {
        return 0;
    }
    int32_t r = (int32_t)(x - k * LN2_Q30);
    int32_t p = ONE;
    for (int n = 12; n >= 1; n--) {
        int32_t term = fx_mul_unit(r, p);
        p = ONE - (int32_t)((term + n / 2) / n);
    }
    return (int32_t)fx_round_shift(p, (int)k);
}

/* Products in Q4.58 (each rounded at 2^-58, far below the result's 2^-30): four int32
 * products sum to 2^64 at worst, which Q2.60 would overflow for non-unit inputs. */
static int64_t product58(int32_t a, int32_t b)
{
    return fx_round_shift((int64_t)a * b, 2);
}

static int32_t round58(int64_t x)
{
    return fx_saturate(fx_round_shift(x, 28));
}

fx_quat_t fx_quat_multiply(fx_quat_t p, fx_quat_t q)
{
    return (fx_quat_t){
        round58(product58(p.w, q.w) - product58(p.x, q.x) - product58(p.y, q.y) -
                product58(p.z, q.z)),
        round58(product58(p.w, q.x) + product58(p.x, q.w) + product58(p.y, q.z) -
                product58(p.z, q.y)),
        round58(product58(p.w, q.y) - product58(p.x, q.z) + product58(p.y, q.w) +
                product58(p.z, q.x)),
        round58(product58(p.w, q.z) + product58(p.x, q.y) - product58(p.y, q.x) +
                product58(p.z, q.w)),
    };
}

fx_quat_t fx_quat_conjugate(fx_quat_t q)
{
    return (fx_quat_t){q.w, fx_neg(q.x), fx_neg(q.y), fx_neg(q.z)};
}

int64_t fx_quat_dot(fx_quat_t p, fx_quat_t q)
{
    return product58(p.w, q.w) + product58(p.x, q.x) + product58(p.y, q.y) + product58(p.z, q.z);
}

/* The general case: any norm, 1/sqrt by fx_rsqrt. */
static fx_quat_t normalise_any(fx_quat_t q)
{
    /* Sum of squares in Q2.58 as unsigned: four squares of int32 do not fit Q60 signed. */
    uint64_t n2 = 0;
    const int32_t c[4] = {q.w, q.x, q.y, q.z};
    for (int i = 0; i < 4; i++) {
        uint64_t s = (uint64_t)((int64_t)c[i] * c[i]);
        n2 += (s + 2) >> 2;
    }
    if (n2 == 0) {
        return (fx_quat_t){ONE, 0, 0, 0};
    }
    fx_scaled_t inv;
    if (n2 > (uint64_t)INT64_MAX) {
        inv = fx_rsqrt(fx_scaled_from_int64((int64_t)(n2 >> 1), -57));
    } else {
        inv = fx_rsqrt(fx_scaled_from_int64((int64_t)n2, -58));
    }
    int32_t out[4];
    for (int i = 0; i < 4; i++) {
        out[i] = fx_saturate(fx_shift64((int64_t)c[i] * inv.m, inv.e));
    }
    return (fx_quat_t){out[0], out[1], out[2], out[3]};
}

static uint32_t component_magnitude(int32_t x)
{
    return x < 0 ? (uint32_t)0 - (uint32_t)x : (uint32_t)x;
}

/* Near unit (| |q|^2 - 1 | < 2^-10: every quaternion the filter and the fit renormalise, and
 * a robot's hand pose) by the series 1/sqrt(1 + d) = 1 - d/2 + 3d^2/8 - 5d^3/16 (the next
 * term is below 2^-41) on the exact |q|^2: each component rounds once, ~0.5 LSB, at a fifth
 * of the general path's cost. Components all below 2^-2 are first scaled up by a power of
 * two: the general path's sum of squares keeps 58 fractional bits, which a quaternion of a
 * few LSB would lose. */
fx_quat_t fx_quat_normalise(fx_quat_t q)
{
    const uint64_t one = (uint64_t)1 << 60;
    const uint64_t window = (uint64_t)1 << 50;
    uint64_t n2 = (uint64_t)((int64_t)q.w * q.w) + (uint64_t)((int64_t)q.x * q.x) +
                  (uint64_t)((int64_t)q.y * q.y) + (uint64_t)((int64_t)q.z * q.z);
    /* Each square is at most 2^62: the unsigned sum wraps (to 0) only for four components
     * of exactly -2, outside the window; the general path sums without wrapping. */
    if (n2 > one - window && n2 < one + window) {
        int64_t d = (int64_t)n2 - (int64_t)one;       /* Q60, < 2^50 */
        int32_t d40 = (int32_t)fx_round_shift(d, 20); /* Q40 */
        int64_t d2 = (int64_t)d40 * d40;              /* Q80, <= 2^60 */
        int64_t d3 = fx_round_shift((int64_t)(int32_t)fx_round_shift(d2, 30) * d40, 30);
        int64_t eps = -fx_round_shift(d, 1) + fx_round_shift(3 * fx_round_shift(d2, 20), 3) -
                      fx_round_shift(5 * d3, 4);        /* Q60 */
        int32_t e38 = (int32_t)fx_round_shift(eps, 22); /* Q38, < 2^28 */
        /* |q_i| < 2^30 (1 + 2^-11): the products stay below 2^59. */
        return (fx_quat_t){q.w + (int32_t)fx_round_shift((int64_t)q.w * e38, 38),
                           q.x + (int32_t)fx_round_shift((int64_t)q.x * e38, 38),
                           q.y + (int32_t)fx_round_shift((int64_t)q.y * e38, 38),
                           q.z + (int32_t)fx_round_shift((int64_t)q.z * e38, 38)};
    }
    uint32_t all = component_magnitude(q.w) | component_magnitude(q.x) | component_magnitude(q.y) |
                   component_magnitude(q.z);
    if (all != 0 && all < ((uint32_t)1 << 28)) {
        int32_t scale = (int32_t)1 << (28 - (32 - fx_clz32(all)));
        q = (fx_quat_t){q.w * scale, q.x * scale, q.y * scale, q.z * scale};
    }
    return normalise_any(q);
}

void fx_quat_to_matrix(fx_quat_t q, fx_unit_t m[3][3])
{
    int64_t xx = (int64_t)q.x * q.x, yy = (int64_t)q.y * q.y, zz = (int64_t)q.z * q.z;
    int64_t xy = (int64_t)q.x * q.y, xz = (int64_t)q.x * q.z, yz = (int64_t)q.y * q.z;
    int64_t wx = (int64_t)q.w * q.x, wy = (int64_t)q.w * q.y, wz = (int64_t)q.w * q.z;
    /* 2 * Q2.60 -> Q1.30 is one shift by 29, rounded once per entry. */
    m[0][0] = fx_saturate(ONE - fx_round_shift(yy + zz, 29));
    m[0][1] = fx_saturate(fx_round_shift(xy - wz, 29));
    m[0][2] = fx_saturate(fx_round_shift(xz + wy, 29));
    m[1][0] = fx_saturate(fx_round_shift(xy + wz, 29));
    m[1][1] = fx_saturate(ONE - fx_round_shift(xx + zz, 29));
    m[1][2] = fx_saturate(fx_round_shift(yz - wx, 29));
    m[2][0] = fx_saturate(fx_round_shift(xz - wy, 29));
    m[2][1] = fx_saturate(fx_round_shift(yz + wx, 29));
    m[2][2] = fx_saturate(ONE - fx_round_shift(xx + yy, 29));
}

/* By the matrix, not the float build's cross products: |R_ij| <= 1 bounds every Q1.30
 * product by 2^61 and three-term sums by 2^63 for any int32 v, where the cross-product form
 * needs 2|v| of headroom. */
static fx_vec3_t apply(const fx_unit_t m[3][3], fx_vec3_t v, bool transpose)
{
    const int32_t in[3] = {v.x, v.y, v.z};
    int32_t out[3];
    for (int i = 0; i < 3; i++) {
        int64_t sum = 0;
        for (int j = 0; j < 3; j++) {
            sum += (int64_t)(transpose ? m[j][i] : m[i][j]) * in[j];
        }
        out[i] = fx_saturate(fx_round_shift(sum, 30));
    }
    return (fx_vec3_t){out[0], out[1], out[2]};
}

fx_vec3_t fx_quat_rotate(fx_quat_t q, fx_vec3_t v)
{
    fx_unit_t m[3][3];
    fx_quat_to_matrix(q, m);
    return apply((const fx_unit_t(*)[3])m, v, false);
}

fx_vec3_t fx_quat_rotate_inverse(fx_quat_t q, fx_vec3_t v)
{
    fx_unit_t m[3][3];
    fx_quat_to_matrix(q, m);
    return apply((const fx_unit_t(*)[3])m, v, true);
}

fx_vec3_t fx_matrix_apply_transpose(const fx_unit_t m[3][3], fx_vec3_t v)
{
    return apply(m, v, true);
}

/* round(n / d) for d > 0, halves away from zero. */
static int64_t divide_round(int64_t n, int64_t d)
{
    return n >= 0 ? (n + d / 2) / d : -((-n + d / 2) / d);
}

fx_quat_t fx_quat_from_rotation_vector(fx_vec3_t r)
{
    uint64_t n2 = (uint64_t)((int64_t)r.x * r.x) + (uint64_t)((int64_t)r.y * r.y) +
                  (uint64_t)((int64_t)r.z * r.z);
    /* Half the angle in Q1.30 is the angle's raw Q2.29 value, so n2, |r|^2 in Q58, is the
     * half angle squared in Q60: the series needs no root. */
    const uint64_t series_limit = (uint64_t)26843546 * 26843546; /* half < 0.025, as float */
    if (n2 < series_limit) {
        /* The float build's series: the h^6 terms are below 4e-13, under half an LSB. */
        int32_t h2 = (int32_t)fx_round_shift((int64_t)n2, 30);
        const int32_t k24 = 44739243, k12 = 89478485, k240 = 4473924; /* 1/24, 1/12, 1/240 */
        int32_t cosine = ONE - fx_mul_unit(h2, HALF - fx_mul_unit(h2, k24));
        int32_t scale = HALF - fx_mul_unit(h2, k12 - fx_mul_unit(h2, k240));
        /* Q2.29 * Q1.30 = Q59, 29 bits down to Q1.30. */
        return (fx_quat_t){cosine, fx_mul(r.x, scale, 29), fx_mul(r.y, scale, 29),
                           fx_mul(r.z, scale, 29)};
    }
    uint32_t angle = fx_sqrt_round64(n2); /* Q2.29 */
    fx_unit_t s, c;
    fx_sincos((fx_angle_t)((angle + 1) >> 1), &s, &c);
    /* r_i sin(h) / angle: Q2.29 * Q1.30 / Q2.29 = Q1.30. */
    int32_t v[3];
    const int32_t in[3] = {r.x, r.y, r.z};
    for (int i = 0; i < 3; i++) {
        v[i] = fx_saturate(divide_round((int64_t)in[i] * s, (int64_t)angle));
    }
    return (fx_quat_t){c, v[0], v[1], v[2]};
}

bool fx_cholesky(int n, const int32_t a[FX_SOLVE_MAX][FX_SOLVE_MAX], int a_exp,
                 int32_t l[FX_SOLVE_MAX][FX_SOLVE_MAX], fx_scaled_t inv_pivot[FX_SOLVE_MAX],
                 int *l_exp)
{
    int32_t top = 0;
    for (int i = 0; i < n; i++) {
        if (!(a[i][i] > 0)) {
            return false;
        }
        top = a[i][i] > top ? a[i][i] : top;
    }
    /* a * 2^s with the largest diagonal in [2^28, 2^30) and a_exp - s + 30 even, so that
     * A = A' 2^(2k) with A' = a 2^s / 2^30 and L = L' 2^k exactly. */
    int bits = 32 - fx_clz32((uint32_t)top);
    int s = 30 - bits;
    if (((a_exp - s + 30) % 2) != 0) {
        s--;
    }
    int k = (a_exp - s + 30) / 2;
    int32_t an[FX_SOLVE_MAX][FX_SOLVE_MAX];
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) {
            an[i][j] = fx_shift(a[i][j], s);
        }
    }
    for (int j = 0; j < n; j++) {
        int64_t d = (int64_t)an[j][j] * ONE;
        for (int m = 0; m < j; m++) {
            d -= (int64_t)l[j][m] * l[j][m];
        }
        if (!(d > 0)) {
            return false;
        }
        l[j][j] = (int32_t)fx_sqrt_round64((uint64_t)d);
        inv_pivot[j] = fx_rsqrt(fx_scaled_from_int64(d, -60));
        for (int i = j + 1; i < n; i++) {
            int64_t sum = (int64_t)an[i][j] * ONE;
            for (int m = 0; m < j; m++) {
                sum -= (int64_t)l[i][m] * l[j][m];
            }
            fx_scaled_t v = fx_scaled_mul(fx_scaled_from_int64(sum, -60), inv_pivot[j]);
            l[i][j] = fx_scaled_to_q(v, 30);
        }
        for (int i = 0; i < j; i++) {
            l[i][j] = 0;
        }
    }
    *l_exp = k;
    return true;
}

void fx_cholesky_solve(int n, const int32_t l[FX_SOLVE_MAX][FX_SOLVE_MAX],
                       const fx_scaled_t inv_pivot[FX_SOLVE_MAX], int l_exp,
                       const fx_scaled_t b[FX_SOLVE_MAX], fx_scaled_t x[FX_SOLVE_MAX])
{
    /* Scaled scalars throughout: with a condition number c the intermediate values span
     * sqrt(c) to c of the right-hand side, beyond any fixed format for a damped Gauss-Newton
     * system (c up to ~3e6). */
    fx_scaled_t y[FX_SOLVE_MAX];
    for (int i = 0; i < n; i++) {
        fx_scaled_t sum = b[i];
        for (int m = 0; m < i; m++) {
            sum = fx_scaled_add(sum,
                                fx_scaled_neg(fx_scaled_mul(fx_scaled_from_q(l[i][m], 30), y[m])));
        }
        y[i] = fx_scaled_mul(sum, inv_pivot[i]);
    }
    for (int i = n - 1; i >= 0; i--) {
        fx_scaled_t sum = y[i];
        for (int m = i + 1; m < n; m++) {
            sum = fx_scaled_add(sum,
                                fx_scaled_neg(fx_scaled_mul(fx_scaled_from_q(l[m][i], 30), x[m])));
        }
        x[i] = fx_scaled_mul(sum, inv_pivot[i]);
    }
    for (int i = 0; i < n; i++) {
        if (x[i].m != 0) {
            x[i].e -= 2 * l_exp;
        }
    }
}
