/* Gauss-Newton attitude of attitude_gauss_newton.c in fixed point (fixed_attitude.h).
 *
 * The same algorithm, step for step: in upper-arm axes
 *   A = J^T W J = 4 wg^2 [g^]x^T [g^]x + 4 ww^2 [w0']x^T [w0']x  (+ damping trace/3 I),
 *   b = J^T W r = 2 wg^2 (g^ x r_g) - 2 ww^2 (w0' x R^T r_w),
 * v = A^-1 b, Q+ = normalise(Q [1, -v]), converged when |v|^2 < tol^2, the cost at the last
 * attitude, and the global fit's 12 starts of the tetrahedral group.
 *
 * Number formats. The two blocks of A differ by ~100x with the default weights (and by any
 * ratio a configuration picks), the gradient's two terms cancel at the minimum, and the
 * steps run from ~1 (global fit) down to ~1e-6 (1 kHz tracking): no single Q format fits,
 * so every vector and matrix is block floating point, int32 mantissas with one exponent per
 * vector or matrix, renormalised (one clz) after each product so that its largest entry
 * keeps 30 bits. Products are int32 x int32 -> int64 (one SMULL/SMLAL on a Cortex-M3), sums
 * of at most three, the bound argued at each site. Nothing on the path divides (1/det is a
 * Newton reciprocal) and nothing calls a 64-bit helper: the rounding shifts are inline here
 * rather than fixed_point.c's general, saturating ones, because every magnitude is bounded.
 *
 * Exact identities in place of the float build's subtractions (the same in exact arithmetic;
 * in integers the subtracted term is exactly zero):
 *   g^ = G r with r the third row of R(Q) (Q1.30): [g^]x^T[g^]x = G^2 [r]x^T[r]x, and
 *   g^ x r_g = G (r x g);  w0' x R^T r_w = w0' x R^T w.
 * The cost's residuals g - G r (Q8.53) and R^T w - w0' (Q4.57) are squared unrounded.
 *
 * The solve is the float build's: the adjugate of the symmetric 3x3 (six exact int64
 * cofactors) rounded to a block of int32 mantissas, the determinant from them, one
 * reciprocal. 24 multiplies, no square root; fx_cholesky plus fx_cholesky_solve take three
 * digit-by-digit square roots, three 1/sqrt and ~20 scaled operations (measured: ~5700
 * instructions on a Cortex-M3, more than this whole step). With A and b held to 30 bits of
 * their largest entry, either solve is good to ~cond(A) 2^-31 of the step (the float
 * build's to ~cond(A) 2^-24); tests/test_fixed_attitude.c measures it. */
#include "armpose/fixed/fixed_attitude.h"

#include "armpose/fixed/fixed_math.h"

#define ONE ((int32_t)1 << 30)
#define ZERO_EXP FX_SCALED_ZERO_EXP
#define Q60_ONE ((uint64_t)1 << 60)

static const fx_scaled_t ZERO = {0, ZERO_EXP};
/* 1/3 rounded, normalised: 715827883 * 2^-31. */
static const fx_scaled_t ONE_THIRD = {715827883, -31};

/* Q1.30 unit quaternions: the 12 rotations of the tetrahedral group, as the float build. */
static const fx_quat_t STARTS[12] = {
    {ONE, 0, 0, 0},
    {0, ONE, 0, 0},
    {0, 0, ONE, 0},
    {0, 0, 0, ONE},
    {ONE / 2, ONE / 2, ONE / 2, ONE / 2},
    {ONE / 2, ONE / 2, ONE / 2, -ONE / 2},
    {ONE / 2, ONE / 2, -ONE / 2, ONE / 2},
    {ONE / 2, ONE / 2, -ONE / 2, -ONE / 2},
    {ONE / 2, -ONE / 2, ONE / 2, ONE / 2},
    {ONE / 2, -ONE / 2, ONE / 2, -ONE / 2},
    {ONE / 2, -ONE / 2, -ONE / 2, ONE / 2},
    {ONE / 2, -ONE / 2, -ONE / 2, -ONE / 2},
};

/* ---- inline arithmetic on bounded values ---- */

static inline uint64_t magnitude(int64_t x)
{
    return x < 0 ? (uint64_t)0 - (uint64_t)x : (uint64_t)x;
}

/* Bits of x > 0 (1 .. 64). */
static inline int bit_length(uint64_t x)
{
#if defined(__GNUC__)
    return 64 - __builtin_clzll(x);
#else
    return 64 - fx_clz64(x);
#endif
}

/* floor(x / 2^s + 1/2), fixed_point.c's rounding, for s >= 0 and |x| <= 2^62: one variable
 * shift, then a halving that cannot overflow. 0 beyond 63 bits. */
static inline int64_t rsh(int64_t x, int s)
{
    if (s <= 0) {
        return x;
    }
    if (s > 63) {
        return 0;
    }
    return ((x >> (s - 1)) + 1) >> 1;
}

/* x * 2^-s, rounded for s > 0; for s < 0 the caller bounds the result below 2^63. */
static inline int64_t shr(int64_t x, int s)
{
    return s >= 0 ? rsh(x, s) : (int64_t)((uint64_t)x << -s);
}

/* m * 2^e normalised (|m| in [2^29, 2^30)), for |m| <= 2^62. */
static fx_scaled_t scaled(int64_t m, int e)
{
    if (m == 0) {
        return ZERO;
    }
    int s = bit_length(magnitude(m)) - 30;
    int64_t r = shr(m, s);
    if (r == ONE || r == -ONE) {
        /* Rounded up to 2^30. */
        r /= 2;
        s++;
    }
    return (fx_scaled_t){(int32_t)r, e + s};
}

/* The product of two scalars, normalised (either may be unnormalised: |m| < 2^31). */
static fx_scaled_t scaled_mul(fx_scaled_t a, fx_scaled_t b)
{
    if (a.m == 0 || b.m == 0) {
        return ZERO;
    }
    return scaled((int64_t)a.m * b.m, a.e + b.e);
}

/* a * 2^k, the zero scalar kept as it is. */
static inline fx_scaled_t scaled_times_pow2(fx_scaled_t a, int k)
{
    return a.m == 0 ? a : (fx_scaled_t){a.m, a.e + k};
}

/* a < b for non-negative normalised scalars (false for b <= 0). */
static inline bool scaled_less(fx_scaled_t a, fx_scaled_t b)
{
    if (b.m <= 0) {
        return false;
    }
    if (a.m == 0) {
        return true;
    }
    return a.e != b.e ? a.e < b.e : a.m < b.m;
}

/* in = out * 2^shift, the largest |out_i| in [2^29, 2^30] (2^30 only by rounding up), for
 * |in_i| < 2^62; n entries. The OR of the magnitudes has the bit length of the largest. A
 * zero block gets ZERO_EXP, so that aligning it with another keeps the other's exponent. */
static int normalise_block(const int64_t *in, int32_t *out, int n)
{
    uint64_t all = 0;
    for (int i = 0; i < n; i++) {
        all |= magnitude(in[i]);
    }
    if (all == 0) {
        for (int i = 0; i < n; i++) {
            out[i] = 0;
        }
        return ZERO_EXP;
    }
    int shift = bit_length(all) - 30;
    for (int i = 0; i < n; i++) {
        out[i] = (int32_t)shr(in[i], shift);
    }
    return shift;
}

/* a * 2^ea and b * 2^eb (n entries each) brought to the larger exponent, which is returned:
 * the smaller one's block is shifted right, rounded (to zero beyond 63 bits). */
static int align(int64_t *a, int ea, int64_t *b, int eb, int n)
{
    int64_t *low = ea < eb ? a : b;
    int d = ea < eb ? eb - ea : ea - eb;
    for (int i = 0; i < n; i++) {
        low[i] = rsh(low[i], d);
    }
    return ea < eb ? eb : ea;
}

/* ---- the model ---- */

/* [v]x^T [v]x = |v|^2 I - v v^T, upper triangle (00, 01, 02, 11, 12, 22), exact, for
 * |v_i| <= 2^30 (1 + 2^-20): every entry within 2^61 (1 + 2^-19). */
static void cross_gram(const int32_t v[3], int64_t g[6])
{
    int64_t xx = (int64_t)v[0] * v[0], yy = (int64_t)v[1] * v[1], zz = (int64_t)v[2] * v[2];
    g[0] = yy + zz;
    g[1] = -((int64_t)v[0] * v[1]);
    g[2] = -((int64_t)v[0] * v[2]);
    g[3] = xx + zz;
    g[4] = -((int64_t)v[1] * v[2]);
    g[5] = xx + yy;
}

/* weight * gram * 2^gram_exp as int64 entries times 2^(returned exponent): the Gram rounded
 * to 30 bits (|.| <= 2^30 after the shift by 31), times the weight's mantissa (|.| < 2^30,
 * normalised): |entries| <= 2^60. */
static int weighted_gram(const int64_t gram[6], int gram_exp, fx_scaled_t weight, int64_t out[6])
{
    if (weight.m == 0) {
        for (int i = 0; i < 6; i++) {
            out[i] = 0;
        }
        return ZERO_EXP;
    }
    for (int i = 0; i < 6; i++) {
        out[i] = (int64_t)(int32_t)rsh(gram[i], 31) * weight.m;
    }
    return gram_exp + 31 + weight.e;
}

/* c = a x b exactly, for |a_i| <= 2^30 (1 + 2^-20) and any int32 b: |c_i| <= 2^62 (1 + 2^-20). */
static void cross64(const int32_t a[3], const int32_t b[3], int64_t c[3])
{
    c[0] = (int64_t)a[1] * b[2] - (int64_t)a[2] * b[1];
    c[1] = (int64_t)a[2] * b[0] - (int64_t)a[0] * b[2];
    c[2] = (int64_t)a[0] * b[1] - (int64_t)a[1] * b[0];
}

/* weight * v * 2^v_exp as int64 entries (|.| <= 2^60) times 2^(returned exponent). */
static int weighted_vector(const int64_t v[3], int v_exp, fx_scaled_t weight, int64_t out[3])
{
    int32_t n[3];
    int shift = normalise_block(v, n, 3);
    if (shift == ZERO_EXP || weight.m == 0) {
        out[0] = out[1] = out[2] = 0;
        return ZERO_EXP;
    }
    for (int i = 0; i < 3; i++) {
        out[i] = (int64_t)n[i] * weight.m;
    }
    return shift + v_exp + weight.e;
}

/* |q|^2 in Q60, exact (four squares of int32, each below 2^62, summed unsigned). */
static uint64_t norm_sq_q60(fx_quat_t q)
{
    return (uint64_t)((int64_t)q.w * q.w) + (uint64_t)((int64_t)q.x * q.x) +
           (uint64_t)((int64_t)q.y * q.y) + (uint64_t)((int64_t)q.z * q.z);
}

/* The part of the model that depends on the attitude. */
typedef struct {
    int32_t r[3]; /* third row of R(Q) in Q1.30: g^ = G r */
    int64_t t[3]; /* R^T w in Q4.57 */
} model_t;

/* R(q) as fx_quat_to_matrix (the same rounding, once per entry from exact Q2.60 products),
 * inline and unsaturated: for |q|^2 within 2^-24 of 1 (every caller's) each entry is within
 * 1 + 2^-23, and R^T w within 3 * 2^61.0001 for any int32 w. */
static model_t model_at(fx_quat_t q, fx_vec3_t wrist)
{
    int64_t xx = (int64_t)q.x * q.x, yy = (int64_t)q.y * q.y, zz = (int64_t)q.z * q.z;
    int64_t xy = (int64_t)q.x * q.y, xz = (int64_t)q.x * q.z, yz = (int64_t)q.y * q.z;
    int64_t wx = (int64_t)q.w * q.x, wy = (int64_t)q.w * q.y, wz = (int64_t)q.w * q.z;
    int32_t m00 = (int32_t)(ONE - rsh(yy + zz, 29)), m01 = (int32_t)rsh(xy - wz, 29);
    int32_t m02 = (int32_t)rsh(xz + wy, 29), m10 = (int32_t)rsh(xy + wz, 29);
    int32_t m11 = (int32_t)(ONE - rsh(xx + zz, 29)), m12 = (int32_t)rsh(yz - wx, 29);
    int32_t m20 = (int32_t)rsh(xz - wy, 29), m21 = (int32_t)rsh(yz + wx, 29);
    int32_t m22 = (int32_t)(ONE - rsh(xx + yy, 29));
    model_t md = {{m20, m21, m22}, {0, 0, 0}};
    md.t[0] = (int64_t)m00 * wrist.x + (int64_t)m10 * wrist.y + (int64_t)m20 * wrist.z;
    md.t[1] = (int64_t)m01 * wrist.x + (int64_t)m11 * wrist.y + (int64_t)m21 * wrist.z;
    md.t[2] = (int64_t)m02 * wrist.x + (int64_t)m12 * wrist.y + (int64_t)m22 * wrist.z;
    return md;
}

/* The solver's scalars for one call, normalised, and the weights of both blocks and both
 * gradient terms. */
typedef struct {
    fx_scaled_t gravity_cost;  /* wg^2 */
    fx_scaled_t wrist_cost;    /* ww^2 */
    fx_scaled_t gravity_gram;  /* 4 wg^2 G^2 */
    fx_scaled_t gravity_grad;  /* 2 wg^2 G */
    fx_scaled_t wrist_gram;    /* 4 ww^2 */
    fx_scaled_t wrist_grad;    /* 2 ww^2 */
    fx_scaled_t damping_third; /* damping / 3 */
    fx_scaled_t tolerance_sq;
} weights_t;

static weights_t weights_of(const fx_attitude_solver_t *solver)
{
    weights_t k;
    fx_scaled_t g0 = scaled(solver->gravity, -FX_ACCEL_FRAC);
    k.gravity_cost = scaled(solver->gravity_weight_sq.m, solver->gravity_weight_sq.e);
    k.wrist_cost = scaled(solver->wrist_weight_sq.m, solver->wrist_weight_sq.e);
    fx_scaled_t wg2_g0 = scaled_mul(k.gravity_cost, g0);
    k.gravity_gram = scaled_times_pow2(scaled_mul(wg2_g0, g0), 2);
    k.gravity_grad = scaled_times_pow2(wg2_g0, 1);
    k.wrist_gram = scaled_times_pow2(k.wrist_cost, 2);
    k.wrist_grad = scaled_times_pow2(k.wrist_cost, 1);
    k.damping_third = scaled_mul(solver->damping, ONE_THIRD);
    k.tolerance_sq = scaled(solver->step_tolerance_sq.m, solver->step_tolerance_sq.e);
    return k;
}

/* weight * |v|^2 * 2^(2 v_exp) as int64 (|.| <= 2^61) times 2^(returned exponent): v rounded
 * to 30 bits only when larger (three squares then fit, 3 * 2^60), the sum to 30 bits. */
static int weighted_norm_sq(const int64_t v[3], int v_exp, fx_scaled_t weight, int64_t *out)
{
    uint64_t all = magnitude(v[0]) | magnitude(v[1]) | magnitude(v[2]);
    if (all == 0 || weight.m == 0) {
        *out = 0;
        return ZERO_EXP;
    }
    int shift = bit_length(all) - 30;
    shift = shift < 0 ? 0 : shift;
    int64_t sum = 0;
    for (int i = 0; i < 3; i++) {
        int32_t c = (int32_t)rsh(v[i], shift);
        sum += (int64_t)c * c;
    }
    int32_t s32;
    int e = normalise_block(&sum, &s32, 1);
    *out = (int64_t)s32 * weight.m;
    return e + 2 * (shift + v_exp) + weight.e;
}

/* 1/2 (wg^2 |g - G r|^2 + ww^2 |R^T w - w0'|^2). */
static fx_scaled_t model_cost(const weights_t *k, fx_accel_t gravity,
                              const fx_attitude_measurement_t *measurement, const model_t *md)
{
    const int32_t g[3] = {measurement->gravity.x, measurement->gravity.y, measurement->gravity.z};
    const int32_t u[3] = {measurement->wrist_upper_arm.x, measurement->wrist_upper_arm.y,
                          measurement->wrist_upper_arm.z};
    int64_t rg[3], rw[3];
    for (int i = 0; i < 3; i++) {
        /* g - G r at Q8.53: each term within 2^61 (1 + 2^-23). */
        rg[i] = (int64_t)g[i] * ONE - (int64_t)gravity * md->r[i];
        /* R^T w - w0' at Q4.57: |R^T w| <= |w| 2^30 (1 + 2^-23) < 2^61.8, |w0'| 2^30 <= 2^61. */
        rw[i] = md->t[i] - (int64_t)u[i] * ONE;
    }
    int64_t cg, cw;
    int eg = weighted_norm_sq(rg, -FX_ACCEL_FRAC - 30, k->gravity_cost, &cg);
    int ew = weighted_norm_sq(rw, -FX_LENGTH_FRAC - 30, k->wrist_cost, &cw);
    int e = align(&cg, eg, &cw, ew, 1);
    return scaled(cg + cw, e - 1);
}

void fx_attitude_solver_from_float(fx_attitude_solver_t *solver, const attitude_solver_t *source)
{
    double wg = (double)source->gravity_weight, ww = (double)source->wrist_weight;
    double tol = (double)source->step_tolerance;
    solver->gravity_weight_sq = fx_scaled_from_double(wg * wg);
    solver->wrist_weight_sq = fx_scaled_from_double(ww * ww);
    solver->damping = fx_scaled_from_double((double)source->damping);
    solver->step_tolerance_sq = fx_scaled_from_double(tol * tol);
    solver->gravity = fx_from_double((double)source->gravity_mps2, FX_ACCEL_FRAC);
}

fx_scaled_t fx_attitude_cost(const fx_attitude_solver_t *solver,
                             const fx_attitude_measurement_t *measurement, fx_quat_t attitude)
{
    /* A unit attitude (within 2^-24, as every fit's) is taken as it is, so that a fit's cost
     * is this function's at its attitude bit for bit; any other is normalised first (the
     * rotation matrix, and the bounds on its products, assume a unit quaternion). */
    uint64_t n2 = norm_sq_q60(attitude);
    const uint64_t window = (uint64_t)1 << 36;
    if (!(n2 > Q60_ONE - window && n2 < Q60_ONE + window)) {
        attitude = fx_quat_normalise(attitude);
    }
    weights_t k = weights_of(solver);
    model_t md = model_at(attitude, measurement->wrist);
    return model_cost(&k, solver->gravity, measurement, &md);
}

/* 1 / x for x > 0, as m 2^e with m in [2^29, 2^30]: x = d 2^(n - 32) with d in [2^31, 2^32)
 * (x's top 32 bits, rounded), a linear seed 48/17 - 32/17 d' (d' = d / 2^32 in [1/2, 1),
 * relative error <= 1/17) and three Newton steps y <- y (2 - d' y) in Q2.30 (1/17 ->
 * 3.5e-3 -> 1.2e-5 -> 1.4e-10), then the rounding floor: ~2^-30 relative. Six UMULLs. */
static int32_t reciprocal(int64_t x, int *e)
{
    int n = bit_length((uint64_t)x);
    uint64_t top = n > 32 ? (uint64_t)rsh(x, n - 32) : (uint64_t)x << (32 - n);
    if (top >> 32) {
        /* Rounded up to 2^32. */
        top >>= 1;
        n++;
    }
    uint32_t d = (uint32_t)top;
    uint32_t y = 3031741622u - (uint32_t)(((uint64_t)2021161081u * d) >> 32);
    for (int i = 0; i < 3; i++) {
        /* d' y <= 1 (1 + 2^-29) (Newton approaches from below): Q62 below 2^63. */
        uint64_t dy = (uint64_t)d * y;
        uint64_t two_minus = dy < ((uint64_t)1 << 63) ? ((uint64_t)1 << 63) - dy : 0;
        uint32_t f = (uint32_t)((two_minus + ((uint64_t)1 << 30)) >> 31); /* Q1.31, < 1.07 */
        y = (uint32_t)(((uint64_t)y * f + ((uint64_t)1 << 30)) >> 31);    /* Q2.30, [1, 2] */
    }
    /* x = d' 2^n, so 1/x = y 2^-30 2^-n, y in [2^30, 2^31]: halved into int32. */
    *e = -29 - n;
    return (int32_t)((y + 1u) >> 1);
}

/* v * 2^v_exp = a^-1 b for the damped normal equations a * 2^a_exp (upper triangle, int32
 * mantissas, the information) and the gradient b * 2^b_exp. False when the determinant is
 * not positive (the float build's solve3). */
static bool solve(const int32_t a[6], int a_exp, const int32_t b[3], int b_exp, int32_t v[3],
                  int *v_exp)
{
    const int32_t a00 = a[0], a01 = a[1], a02 = a[2], a11 = a[3], a12 = a[4], a22 = a[5];
    /* Cofactors of the symmetric matrix (the adjugate is symmetric): |a| <= 2^30, so each
     * is within 2^61, exact. */
    int64_t c64[6] = {
        (int64_t)a11 * a22 - (int64_t)a12 * a12, (int64_t)a12 * a02 - (int64_t)a01 * a22,
        (int64_t)a01 * a12 - (int64_t)a11 * a02, (int64_t)a00 * a22 - (int64_t)a02 * a02,
        (int64_t)a02 * a01 - (int64_t)a00 * a12, (int64_t)a00 * a11 - (int64_t)a01 * a01,
    };
    int32_t c[6];
    if (normalise_block(c64, c, 6) == ZERO_EXP) {
        return false;
    }
    /* The cofactors' common exponent cancels between adj(a) b and det(a). */
    int64_t det = (int64_t)a00 * c[0] + (int64_t)a01 * c[1] + (int64_t)a02 * c[2];
    if (!(det > 0)) {
        return false;
    }
    /* adj(a) b: three products of 2^30 x 2^30. */
    int64_t x64[3] = {
        (int64_t)c[0] * b[0] + (int64_t)c[1] * b[1] + (int64_t)c[2] * b[2],
        (int64_t)c[1] * b[0] + (int64_t)c[3] * b[1] + (int64_t)c[4] * b[2],
        (int64_t)c[2] * b[0] + (int64_t)c[4] * b[1] + (int64_t)c[5] * b[2],
    };
    int32_t x[3];
    int x_exp = normalise_block(x64, x, 3);
    if (x_exp == ZERO_EXP) {
        v[0] = v[1] = v[2] = 0;
        *v_exp = ZERO_EXP;
        return true;
    }
    int inverse_exp;
    int32_t inverse = reciprocal(det, &inverse_exp);
    int64_t s64[3] = {(int64_t)x[0] * inverse, (int64_t)x[1] * inverse, (int64_t)x[2] * inverse};
    /* A = a 2^a_exp: adj(A) = adj(a) 2^(2 a_exp), det(A) = det(a) 2^(3 a_exp). */
    *v_exp = normalise_block(s64, v, 3) + x_exp + inverse_exp + b_exp - a_exp;
    return true;
}

/* normalise(q [1, -v]) for v = s 2^s_exp, |s_i| <= 2^30, q unit. */
static fx_quat_t apply_step(fx_quat_t q, const int32_t s[3], int s_exp)
{
    if (s_exp == ZERO_EXP) {
        return q;
    }
    fx_quat_t p;
    if (s_exp <= -31) {
        /* |v_i| <= 1/2, the tracking steps: q + q [0, -v] with the increment summed exactly
         * (three products of 2^30 x 2^30) and rounded once per component to Q1.30; every
         * component of the sum is within |q| sqrt(1 + |v|^2) <= 1.33. */
        int64_t d[4] = {
            (int64_t)q.x * s[0] + (int64_t)q.y * s[1] + (int64_t)q.z * s[2],
            -((int64_t)q.w * s[0] + (int64_t)q.y * s[2] - (int64_t)q.z * s[1]),
            -((int64_t)q.w * s[1] - (int64_t)q.x * s[2] + (int64_t)q.z * s[0]),
            -((int64_t)q.w * s[2] + (int64_t)q.x * s[1] - (int64_t)q.y * s[0]),
        };
        int sh = -s_exp;
        p = (fx_quat_t){q.w + (int32_t)rsh(d[0], sh), q.x + (int32_t)rsh(d[1], sh),
                        q.y + (int32_t)rsh(d[2], sh), q.z + (int32_t)rsh(d[3], sh)};
    } else {
        /* Large steps (the global fit's first): [1, -v] 2^-(s_exp + 31) in Q1.30, every
         * component within 2^30; the scale goes with the normalisation. */
        fx_quat_t inc = {(int32_t)shr(1, 1 + s_exp), (int32_t)rsh(-(int64_t)s[0], 1),
                         (int32_t)rsh(-(int64_t)s[1], 1), (int32_t)rsh(-(int64_t)s[2], 1)};
        p = fx_quat_multiply(q, inc);
    }
    return fx_quat_normalise(p);
}

fx_attitude_fit_t fx_attitude_gauss_newton(const fx_attitude_solver_t *solver,
                                           const fx_attitude_measurement_t *measurement,
                                           fx_quat_t start, uint32_t max_iterations)
{
    fx_attitude_fit_t fit = {fx_quat_normalise(start), ZERO, {{0}}, 0, 0, false};
    weights_t k = weights_of(solver);
    model_t md = model_at(fit.attitude, measurement->wrist);

    /* The wrist block depends only on w0': once per call, as the float build. */
    const int64_t u64[3] = {measurement->wrist_upper_arm.x, measurement->wrist_upper_arm.y,
                            measurement->wrist_upper_arm.z};
    int32_t u[3];
    int u_exp = normalise_block(u64, u, 3);
    u_exp = u_exp == ZERO_EXP ? ZERO_EXP : u_exp - FX_LENGTH_FRAC;
    int64_t gram[6];
    cross_gram(u, gram);
    int64_t wrist_block[6];
    int wrist_exp = weighted_gram(gram, 2 * u_exp, k.wrist_gram, wrist_block);
    const int32_t g[3] = {measurement->gravity.x, measurement->gravity.y, measurement->gravity.z};

    while (fit.iterations < max_iterations) {
        /* A = wrist block + gravity block, each within 2^60 at its own exponent, summed at
         * the larger: within 2^61. */
        int64_t a64[6], gravity_block[6];
        cross_gram(md.r, gram);
        int e = weighted_gram(gram, -2 * FX_UNIT_FRAC, k.gravity_gram, gravity_block);
        for (int i = 0; i < 6; i++) {
            a64[i] = wrist_block[i];
        }
        e = align(a64, wrist_exp, gravity_block, e, 6);
        for (int i = 0; i < 6; i++) {
            a64[i] += gravity_block[i];
        }
        /* Levenberg term damping trace / 3 (the trace within 3 * 2^61), as p 2^ep with
         * |p| <= 2^60; room is made when it would exceed 2^61 in A's units. */
        int64_t trace = a64[0] + a64[3] + a64[5];
        int32_t t32;
        int ep = normalise_block(&trace, &t32, 1);
        if (ep != ZERO_EXP && k.damping_third.m != 0) {
            int64_t p = (int64_t)t32 * k.damping_third.m;
            ep += e + k.damping_third.e;
            if (ep - e > 1) {
                for (int i = 0; i < 6; i++) {
                    a64[i] = rsh(a64[i], ep - e - 1);
                }
                e = ep - 1;
            }
            int64_t d = shr(p, e - ep);
            a64[0] += d;
            a64[3] += d;
            a64[5] += d;
        }
        int32_t a[6];
        int a_exp = normalise_block(a64, a, 6);
        if (a_exp == ZERO_EXP) {
            break;
        }
        a_exp += e;

        /* b = 2 wg^2 G (r x g) - 2 ww^2 (w0' x R^T w), each term within 2^60, the
         * difference at the larger exponent. */
        int64_t bg[3], bw[3], cross[3];
        cross64(md.r, g, cross);
        int eg = weighted_vector(cross, -FX_UNIT_FRAC - FX_ACCEL_FRAC, k.gravity_grad, bg);
        int32_t t[3];
        int t_exp = normalise_block(md.t, t, 3);
        cross64(u, t, cross);
        int ew = weighted_vector(cross, u_exp + t_exp - FX_LENGTH_FRAC - 30, k.wrist_grad, bw);
        int eb = align(bg, eg, bw, ew, 3);
        for (int i = 0; i < 3; i++) {
            bg[i] -= bw[i];
        }
        int32_t b[3];
        int b_exp = normalise_block(bg, b, 3);
        b_exp = b_exp == ZERO_EXP ? ZERO_EXP : b_exp + eb;

        int32_t step[3];
        int step_exp;
        if (!solve(a, a_exp, b, b_exp, step, &step_exp)) {
            break;
        }
        fit.information[0][0] = a[0];
        fit.information[0][1] = fit.information[1][0] = a[1];
        fit.information[0][2] = fit.information[2][0] = a[2];
        fit.information[1][1] = a[3];
        fit.information[1][2] = fit.information[2][1] = a[4];
        fit.information[2][2] = a[5];
        fit.information_exp = a_exp;

        fit.attitude = apply_step(fit.attitude, step, step_exp);
        fit.iterations++;
        md = model_at(fit.attitude, measurement->wrist);
        int64_t step_sq =
            (int64_t)step[0] * step[0] + (int64_t)step[1] * step[1] + (int64_t)step[2] * step[2];
        if (scaled_less(scaled(step_sq, 2 * step_exp), k.tolerance_sq)) {
            fit.converged = true;
            break;
        }
    }
    fit.cost = model_cost(&k, solver->gravity, measurement, &md);
    return fit;
}

fx_attitude_fit_t fx_attitude_global_fit(const fx_attitude_solver_t *solver,
                                         const fx_attitude_measurement_t *measurement,
                                         uint32_t max_iterations)
{
    fx_attitude_fit_t best =
        fx_attitude_gauss_newton(solver, measurement, STARTS[0], max_iterations);
    for (int i = 1; i < 12; i++) {
        fx_attitude_fit_t fit =
            fx_attitude_gauss_newton(solver, measurement, STARTS[i], max_iterations);
        if (scaled_less(fit.cost, best.cost)) {
            best = fit;
        }
    }
    return best;
}
