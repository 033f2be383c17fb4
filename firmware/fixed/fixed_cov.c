#include "armpose/fixed/fixed_cov.h"

#include <stddef.h>

#include "armpose/fixed/fixed_math.h"

/* Every operation works in place on the int32 matrix: positive definiteness bounds each
 * |m_ij| by sqrt(m_ii m_jj) < 2^30, and the few results that can leave int32 (a diagonal
 * grown by process noise, the quaternion block after a rotation) are held in int64 until
 * their group's exponent is known. A group is re-normalised only when its largest diagonal
 * leaves [2^28, 2^30), by whole bits; usually only the rate groups move (their variance
 * grows ~200x in predict and falls back in the gyro update, every step). README.md in this
 * folder, "Covariance", has the cost figures. */

#define N FX_COV_N
#define Q FX_COV_QUAT

#define LOW_DIAGONAL ((int64_t)1 << 28)
#define HIGH_DIAGONAL ((int64_t)1 << 30)
#define HALF30 ((int64_t)1 << 29)

static const fx_scaled_t SCALED_ZERO = {0, FX_SCALED_ZERO_EXP};

int fx_cov_group(int i)
{
    return i < FX_COV_QUAT ? i : FX_COV_QUAT;
}

/* The exponent move that brings a group's largest diagonal top into [2^28, 2^30): the
 * diagonal then moves by -2 delta bits. Zero for a non-positive top (nothing to scale by;
 * left for the tests' definiteness check to see). */
static int group_delta(int64_t top)
{
    if (top >= LOW_DIAGONAL && top < HIGH_DIAGONAL) {
        return 0;
    }
    if (top <= 0) {
        return 0;
    }
    int bits = 64 - fx_clz64((uint64_t)top);
    /* floor((bits - 29) / 2): bits - 2 delta is 29 or 30. */
    return (bits - 29) >> 1;
}

/* x 2^s rounded (s < 0) or saturated (s > 0), for the whole-bit moves of re-normalisation. */
static inline int32_t scale_entry(int32_t x, int s)
{
    if (s < 0) {
        int k = -s;
        if (k >= 32) {
            return 0; /* |x| / 2^32 < 1/2 rounds to 0 */
        }
        return (x >> k) + ((x >> (k - 1)) & 1);
    }
    if (s == 0) {
        return x;
    }
    if (s < 31) {
        int32_t limit = INT32_MAX >> s;
        if (x <= limit && x >= -limit) {
            return x * (1 << s);
        }
    }
    return fx_saturate(fx_shift64(x, s));
}

/* Moves every group's exponent by delta[g] and m_ij by -(delta_i + delta_j) bits, touching
 * only the rows and columns of groups that move. The diagonals are left alone when the caller
 * writes them itself from wider values (skip_diagonal). */
static void rescale(fx_cov_t *cov, const int delta[FX_COV_GROUPS], bool skip_diagonal)
{
    int d[N];
    int moved[N];
    int count = 0;
    for (int j = 0; j < N; j++) {
        d[j] = delta[fx_cov_group(j)];
        if (d[j] != 0) {
            moved[count++] = j;
        }
    }
    for (int n = 0; n < count; n++) {
        const int i = moved[n];
        const int di = d[i];
        int32_t *row = cov->m[i];
        for (int j = 0; j < N; j++) {
            if (j == i) {
                if (!skip_diagonal) {
                    row[i] = scale_entry(row[i], -2 * di);
                }
                continue;
            }
            if (d[j] != 0 && j < i) {
                continue; /* moved as an entry of row j already */
            }
            int32_t v = scale_entry(row[j], -(di + d[j]));
            row[j] = v;
            cov->m[j][i] = v;
        }
    }
    for (int g = 0; g < FX_COV_GROUPS; g++) {
        cov->e[g] += delta[g];
    }
}

/* A variance in the raw units of group g's diagonal, 2^(2 e_g - 30). */
static int64_t diagonal_units(const fx_cov_t *cov, int g, fx_scaled_t var)
{
    if (var.m == 0) {
        return 0;
    }
    int s = var.e + 30 - 2 * cov->e[g];
    return fx_shift64(var.m, s < -64 ? -64 : s);
}

void fx_cov_init(fx_cov_t *cov, fx_scaled_t rate_var, fx_scaled_t bias_var, fx_scaled_t quat_var)
{
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++) {
            cov->m[i][j] = 0;
        }
    }
    for (int g = 0; g < FX_COV_GROUPS; g++) {
        fx_scaled_t var = g < FX_COV_BIAS ? rate_var : g < FX_COV_QUAT ? bias_var : quat_var;
        /* Start at the variance's own exponent, so that normalising only trims a bit. */
        cov->e[g] = (var.e + 30) / 2;
        int64_t d = diagonal_units(cov, g, var);
        int delta = group_delta(d);
        cov->e[g] += delta;
        int32_t v = fx_saturate(fx_shift64(d, -2 * delta));
        if (g < Q) {
            cov->m[g][g] = v;
        } else {
            for (int k = Q; k < N; k++) {
                cov->m[k][k] = v;
            }
        }
    }
}

fx_scaled_t fx_cov_get(const fx_cov_t *cov, int i, int j)
{
    return fx_scaled_from_int64(cov->m[i][j],
                                cov->e[fx_cov_group(i)] + cov->e[fx_cov_group(j)] - 30);
}

/* round(x a / 2^30) for |a| <= 2^30: no larger than |x|, so it cannot leave int32. */
static int32_t scale_unit(int32_t x, fx_unit_t a)
{
    return (int32_t)(((int64_t)x * a + HALF30) >> 30);
}

void fx_cov_predict_rate(fx_cov_t *cov, fx_unit_t decay, fx_scaled_t rate_var, fx_scaled_t bias_var)
{
    /* A decay above one would break the in-place bound (and the model): clamp it. */
    fx_unit_t a = decay > FX_ONE_UNIT ? FX_ONE_UNIT : decay < 0 ? 0 : decay;
    /* The new diagonals first (the rate block gets a^2, rounded twice as in the float
     * code's two passes), so that the groups they move are known before the decay pass:
     * the rate groups, which move at nearly every step, are shifted within it. */
    int delta[FX_COV_GROUPS] = {0};
    int64_t d[Q];
    bool bias_moved = false;
    for (int i = 0; i < Q; i++) {
        int32_t kept = i < FX_COV_BIAS ? scale_unit(scale_unit(cov->m[i][i], a), a) : cov->m[i][i];
        d[i] = kept + diagonal_units(cov, i, i < FX_COV_BIAS ? rate_var : bias_var);
        delta[i] = group_delta(d[i]);
        bias_moved = bias_moved || (i >= FX_COV_BIAS && delta[i] != 0);
    }
    /* Rate rows times a, rate columns times a again, then each entry's move: the values of
     * a decay pass followed by rescale, in one pass. Every entry touching a rate state is in
     * these rows (the rate states come first). */
    int dj[N];
    for (int j = 0; j < N; j++) {
        dj[j] = j < Q ? delta[j] : 0;
    }
    for (int i = FX_COV_RATE; i < FX_COV_RATE + 3; i++) {
        for (int j = i + 1; j < N; j++) {
            int32_t v = scale_unit(cov->m[i][j], a);
            if (j < FX_COV_RATE + 3) {
                v = scale_unit(v, a);
            }
            const int s = dj[i] + dj[j];
            if (s != 0) {
                v = scale_entry(v, -s);
            }
            cov->m[i][j] = v;
            cov->m[j][i] = v;
        }
    }
    if (bias_moved) {
        /* The bias rows' remaining entries (their rate columns moved in the pass above):
         * each moved once by both its states' moves, as rescale would. */
        for (int i = FX_COV_BIAS; i < Q; i++) {
            if (dj[i] == 0) {
                continue;
            }
            for (int j = FX_COV_BIAS; j < N; j++) {
                if (j == i || (j < i && dj[j] != 0)) {
                    continue;
                }
                int32_t v = scale_entry(cov->m[i][j], -(dj[i] + dj[j]));
                cov->m[i][j] = v;
                cov->m[j][i] = v;
            }
        }
    }
    for (int g = 0; g < Q; g++) {
        cov->e[g] += delta[g];
    }
    for (int i = 0; i < Q; i++) {
        cov->m[i][i] = fx_saturate(delta[i] == 0 ? d[i] : fx_shift64(d[i], -2 * delta[i]));
    }
}

/* The rate terms' scale in fx_cov_propagate: their product sum is in units of 2^t of m's;
 * half is its rounding half where it is rounded on its own (t < 30), else 0. */
typedef struct {
    int64_t half;
    int t;
} rate_scale_t;

/* rate_sum / 2^t + quat_sum / 2^30 in m's units, rounded; |rate_sum|, |quat_sum| < 2^62
 * (callers' headroom). For t >= 30 (every step at 1 kHz, t ~ 37-45) the rate part joins
 * quat_sum 30 bits below m's last bit (truncated there, 2^-30 of an LSB) and the sum is
 * rounded once: rounding the rate part to m's units first doubled the error that a
 * single step adds to the bias in the initial transient (test_fixed_ekf's one-step bound),
 * where the rate-bias anticorrelation amplifies it. For t < 30 the part can exceed 2^32 of
 * m's units and is rounded apart. */
static int64_t rate_and_quat(rate_scale_t scale, int64_t rate_sum, int64_t quat_sum)
{
    if (scale.t >= 30) {
        return ((rate_sum >> (scale.t - 30)) + HALF30 + quat_sum) >> 30;
    }
    return (rate_sum >> scale.t) + ((quat_sum + HALF30) >> 30);
}

void fx_cov_propagate(fx_cov_t *cov, fx_quat_t q, fx_quat_t dq, fx_time_t h, fx_scaled_t quat_var)
{
    /* F' = S^-1 F S in the scaled coordinates of m: the rotation block stays Rm(dq) (one
     * exponent for the quaternion), B becomes B_rk 2^(e_k - e_q). h is normalised first so
     * that the small entries of B (~5e-4 at 1 kHz) keep 30 bits instead of Q1.30's 19. */
    int hb = 29 - (32 - fx_clz32((uint32_t)(h > 0 ? h : 0)));
    int32_t hn = h > 0 ? fx_shift(h, hb) : 0;
    const int32_t lq[4][3] = {
        {-q.x, -q.y, -q.z},
        {q.w, -q.z, q.y},
        {q.z, q.w, -q.x},
        {-q.y, q.x, q.w},
    };
    /* m_ik B'_rk in m's units is m_ik b_rk 2^(e_k - e_q - hb - 30). One shift for the three
     * rate terms together: each column k is pre-shifted to the largest column's exponent
     * (the largest keeps its bits; the others lose only bits below the sum's LSB), so that
     * the rate part of a sum is sum_k m_ik b_rk / 2^t (see rate_and_quat); |b| <= 2^29 + 1
     * (hn < 2^29) leaves room for a rounding half 2^(t - 1), t <= 62. */
    int b_shift[3];
    int top_shift = INT32_MIN;
    for (int k = 0; k < 3; k++) {
        b_shift[k] = cov->e[fx_cov_group(FX_COV_RATE + k)] - cov->e[Q] - hb - 30;
        top_shift = b_shift[k] > top_shift ? b_shift[k] : top_shift;
    }
    /* Outside [1, 62] only for scales no session reaches (B' entries above 2^30 or below
     * 2^-32 of the quaternion's): b gives up its low bits there. */
    int t_rate = -top_shift;
    int extra = t_rate > 62 ? t_rate - 62 : 0;
    if (t_rate < 1) {
        extra = 1 - t_rate; /* b shrinks while t stays 1: the part as large as 2^31 m */
        t_rate = 1;
    }
    t_rate = t_rate > 62 ? 62 : t_rate;
    int32_t b[4][3];
    for (int k = 0; k < 3; k++) {
        int drop = top_shift - b_shift[k] + extra;
        for (int r = 0; r < 4; r++) {
            int32_t full = fx_mul_unit(hn, lq[r][k]);
            b[r][k] = drop >= 32 ? 0 : (int32_t)fx_round_shift(full, drop);
        }
    }
    const rate_scale_t scale = {t_rate >= 30 ? 0 : (int64_t)1 << (t_rate - 1), t_rate};
    const int32_t rm[4][4] = {
        {dq.w, -dq.x, -dq.y, -dq.z},
        {dq.x, dq.w, dq.z, -dq.y},
        {dq.y, -dq.z, dq.w, dq.x},
        {dq.z, dq.y, -dq.x, dq.w},
    };

    /* t = P[:, rate] B'^T + P[:, quat] Rm^T for every row, in m's units, int32 saturated
     * (the quaternion rows' by ~2^31 at most: |t_ir| <= sqrt(m_ii m'_rr)). Headroom of each
     * int64 sum: |b| <= 2^30 over three terms, sum_k |Rm_rk| <= 2 (a unit quaternion's
     * row), so |sum| < 2^62 + 2^61 for any int32 m. The quaternion rows first: the rate
     * and bias rows' results overwrite the quaternion rows' rate columns (the mirror). */
    int32_t t[N][4];
    for (int n = 0; n < N; n++) {
        int i = (n + Q) % N;
        const int32_t *mi = cov->m[i];
        for (int r = 0; r < 4; r++) {
            int64_t rate_sum = scale.half + (int64_t)mi[0] * b[r][0] + (int64_t)mi[1] * b[r][1] +
                               (int64_t)mi[2] * b[r][2];
            int64_t quat_sum = (int64_t)mi[Q] * rm[r][0] + (int64_t)mi[Q + 1] * rm[r][1] +
                               (int64_t)mi[Q + 2] * rm[r][2] + (int64_t)mi[Q + 3] * rm[r][3];
            t[i][r] = fx_saturate(rate_and_quat(scale, rate_sum, quat_sum));
        }
        if (i < Q) {
            for (int r = 0; r < 4; r++) {
                cov->m[i][Q + r] = t[i][r];
                cov->m[Q + r][i] = t[i][r];
            }
        }
    }
    /* P'_qq = B' X + Rm W from t's rate and quaternion rows, held wide until the group's
     * exponent is known: a rotation can move the largest diagonal above 2^30. */
    const int64_t noise = diagonal_units(cov, Q, quat_var);
    int64_t w[4][4];
    int64_t top = 0;
    for (int r = 0; r < 4; r++) {
        for (int c = r; c < 4; c++) {
            int64_t rate_sum = scale.half + (int64_t)b[r][0] * t[0][c] +
                               (int64_t)b[r][1] * t[1][c] + (int64_t)b[r][2] * t[2][c];
            int64_t quat_sum = (int64_t)rm[r][0] * t[Q][c] + (int64_t)rm[r][1] * t[Q + 1][c] +
                               (int64_t)rm[r][2] * t[Q + 2][c] + (int64_t)rm[r][3] * t[Q + 3][c];
            w[r][c] = rate_and_quat(scale, rate_sum, quat_sum);
        }
        w[r][r] += noise;
        top = w[r][r] > top ? w[r][r] : top;
    }
    int delta = group_delta(top);
    for (int r = 0; r < 4; r++) {
        for (int c = r; c < 4; c++) {
            int32_t v = fx_saturate(delta == 0 ? w[r][c] : fx_shift64(w[r][c], -2 * delta));
            cov->m[Q + r][Q + c] = v;
            cov->m[Q + c][Q + r] = v;
        }
    }
    if (delta != 0) {
        for (int i = 0; i < Q; i++) {
            for (int r = 0; r < 4; r++) {
                int32_t v = scale_entry(cov->m[i][Q + r], -delta);
                cov->m[i][Q + r] = v;
                cov->m[Q + r][i] = v;
            }
        }
        cov->e[Q] += delta;
    }
}

/* a - b saturated; with GCC and Clang the overflow flag of one subtraction. */
static inline int32_t sub_saturate(int32_t a, int32_t b)
{
#if defined(__GNUC__)
    int32_t r;
    if (__builtin_sub_overflow(a, b, &r)) {
        return fx_saturate((int64_t)a - b);
    }
    return r;
#else
    return fx_saturate((int64_t)a - b);
#endif
}

/* fx_scaled_from_int64 for |p| < 2^62, inline: ten per measurement row. */
static inline fx_scaled_t scaled_from_product(int64_t p, int e)
{
    if (p == 0) {
        return SCALED_ZERO;
    }
    uint64_t magnitude = p > 0 ? (uint64_t)p : (uint64_t)0 - (uint64_t)p;
    int shift = (64 - fx_clz64(magnitude)) - 30;
    if (shift <= 0) {
        /* Exact: the product has at most 30 bits. */
        return (fx_scaled_t){(int32_t)p * (1 << -shift), (int32_t)(e + shift)};
    }
    int64_t r = (p + ((int64_t)1 << (shift - 1))) >> shift;
    /* Rounding up can carry into bit 30; 2^30 halves exactly. */
    if (r >= ((int64_t)1 << 30) || r <= -((int64_t)1 << 30)) {
        r /= 2;
        shift++;
    }
    return (fx_scaled_t){(int32_t)r, (int32_t)(e + shift)};
}

/* One measurement row, prepared: its nonzero entries (by group, the quaternion's last) and
 * the common exponent g of the scaled row hs = h S, hs_k = hz_k 2^(h_exp + e_k - g) 2^(g - 30). */
typedef struct {
    int32_t hz[N];
    int nz[N];
    int count;
    int h_exp;
    int g;
} row_t;

/* False for a zero row. h is used exactly as given, halved only when an entry exceeds 2^30
 * (no caller's row does), so that four products with any int32 m stay below 2^63: along a
 * near-singular direction of M the cancellation in h M h^T amplifies any change of h. */
static bool prepare_row(const int es[N], const int32_t h[N], int h_exp, row_t *row)
{
    int count = 0;
    uint32_t h_top = 0;
    for (int k = 0; k < N; k++) {
        if (h[k] != 0) {
            uint32_t mag = h[k] < 0 ? (uint32_t)0 - (uint32_t)h[k] : (uint32_t)h[k];
            h_top = mag > h_top ? mag : h_top;
            row->nz[count] = k;
            row->hz[count] = h[k];
            count++;
        }
    }
    if (count == 0) {
        return false;
    }
    if (h_top > ((uint32_t)1 << 30)) {
        for (int n = 0; n < count; n++) {
            row->hz[n] = (int32_t)fx_round_shift(row->hz[n], 1);
        }
        h_exp++;
    }
    int g = INT32_MIN;
    for (int n = 0; n < count; n++) {
        int ek = h_exp + es[row->nz[n]];
        g = ek > g ? ek : g;
    }
    row->count = count;
    row->h_exp = h_exp;
    row->g = g;
    return true;
}

/* u = M hs^T in units of 2^(g - 30). */
static void row_times_m(const fx_cov_t *cov, const row_t *row, int64_t u[N])
{
    const int count = row->count;
    const int32_t *hz = row->hz;
    const int *nz = row->nz;
    /* Each group's product sum goes to the common exponent on its own, 4 bits below Q1.30
     * so that seven of them cannot overflow: shifting h to the common exponent first would
     * drop the low-variance states' bits, which a near-singular M amplifies. */
    int class_end[FX_COV_GROUPS];
    int class_shift[FX_COV_GROUPS];
    int64_t class_half[FX_COV_GROUPS];
    int classes = 0;
    bool h_small = true;
    for (int n = 0; n < count; n++) {
        h_small = h_small && hz[n] < (1 << 30) && hz[n] > -(1 << 30);
        int grp = fx_cov_group(nz[n]);
        if (n + 1 < count && fx_cov_group(nz[n + 1]) == grp) {
            continue;
        }
        int s = row->g - row->h_exp - cov->e[grp] + 4;
        /* A group more than 62 bits below the common exponent contributes under 2^-26 of
         * u's last bit: dropped (its shift marks it). */
        class_shift[classes] = s > 62 ? 63 : s;
        /* The rounding half rides in the accumulator where one product (< 2^61) leaves
         * room for it; a sum of several is rounded after the shift instead. */
        class_half[classes] = s > 62 || n + 1 - (classes > 0 ? class_end[classes - 1] : 0) > 1
                                  ? 0
                                  : (int64_t)1 << (s - 1);
        class_end[classes] = n + 1;
        classes++;
    }
    if (classes == 1 && (count < 4 || h_small)) {
        /* One group (the attitude rows: four quaternion entries): its shift is the 4 guard
         * bits, so u is the exact sum rounded once; four products of any int32 m by
         * |h| < 2^30 stay below 2^63. */
        for (int i = 0; i < N; i++) {
            const int32_t *mi = cov->m[i];
            int64_t sum = HALF30;
            for (int n = 0; n < count; n++) {
                sum += (int64_t)mi[nz[n]] * hz[n];
            }
            u[i] = sum >> 30;
        }
    } else if (classes == 2 && count == 2) {
        /* Two single-state groups (the gyro rows, rate and bias): the smaller one's product
         * is brought to the larger's exponent by the difference of the two shifts (floored
         * 30 bits below u's last bit), then one rounding. */
        const int first = class_shift[0] <= class_shift[1] ? 0 : 1;
        const int d = class_shift[1 - first] - class_shift[0 + first];
        const int k_big = nz[first], k_small = nz[1 - first];
        const int32_t h_big = hz[first], h_small2 = hz[1 - first];
        if (h_big == (1 << 30) && h_small2 == (1 << 30) && d <= 30) {
            /* Both entries one (ekf's gyro rows): floor((a 2^30 + floor(b 2^30 / 2^d)
             * + 2^29) / 2^30) is a + round(b / 2^d), the same value in 32-bit operations. */
            for (int i = 0; i < N; i++) {
                const int32_t b = cov->m[i][k_small];
                /* round(b / 2^d) as (b >> d) + the bit below: the same value as
                 * ((b >> (d - 1)) + 1) >> 1 without its overflow at b = INT32_MAX. */
                const int32_t small = d == 0 ? b : (b >> d) + ((b >> (d - 1)) & 1);
                u[i] = (int64_t)cov->m[i][k_big] + small;
            }
        } else {
            for (int i = 0; i < N; i++) {
                int64_t small = d >= 63 ? 0 : ((int64_t)cov->m[i][k_small] * h_small2) >> d;
                u[i] = ((int64_t)cov->m[i][k_big] * h_big + small + HALF30) >> 30;
            }
        }
    } else {
        for (int i = 0; i < N; i++) {
            const int32_t *mi = cov->m[i];
            int64_t sum = (int64_t)1 << 25;
            int n = 0;
            for (int c = 0; c < classes; c++) {
                int64_t acc = class_half[c];
                for (; n < class_end[c]; n++) {
                    acc += (int64_t)mi[nz[n]] * hz[n];
                }
                if (class_half[c] != 0) {
                    sum += acc >> class_shift[c];
                } else if (class_shift[c] < 63) {
                    sum += fx_round_shift(acc, class_shift[c]);
                }
            }
            u[i] = sum >> 26;
        }
    }
}

/* round(p / 2^k) for |p| < 2^62, any k. For k >= 33
 * the high word alone, exactly: floor(floor((p + 2^(k-1)) / 2^32) / 2^(k-32)) is
 * floor((p + 2^(k-1)) / 2^k), and the half lies in the high word; one SMULL and two 32-bit
 * operations instead of a 64-bit variable shift. */
static inline int64_t product_shift(int64_t p, int k)
{
    if (k >= 33) {
        if (k > 62) {
            return 0; /* |p| / 2^63 < 1/2 */
        }
        const int32_t hi = (int32_t)(p >> 32);
        return (hi + (1 << (k - 33))) >> (k - 32);
    }
    if (k >= 1) {
        return (p + ((int64_t)1 << (k - 1))) >> k;
    }
    return fx_shift64(p, -k);
}

/* round(p / 2^k) where the caller knows the result fits in int32 (|p| < 2^62): for k < 32
 * the two words' shifts without the 64-bit shift's generic both-words case, for k >= 32
 * the high word (product_shift). */
static inline int32_t narrow_shift(int64_t p, int k)
{
    if (k <= 0) {
        return (int32_t)p; /* callers' k <= 0 only for p that already fits */
    }
    if (k < 32) {
        const uint64_t q = (uint64_t)(p + ((int64_t)1 << (k - 1)));
        return (int32_t)(((uint32_t)(q >> 32) << (32 - k)) | ((uint32_t)q >> k));
    }
    return (int32_t)product_shift(p, k);
}

/* sum_k hz_k x_k 2^(h_exp + e_k - g - 4): for |x| <= 2^30 each term is below 2^57, so that
 * ten cannot overflow. hs x = the sum 2^(g - 56) 2^(x's exponent). */
static int64_t row_dot(const row_t *row, const int es[N], const int32_t x[N])
{
    int64_t sum = 0;
    for (int n = 0; n < row->count; n++) {
        int k = row->nz[n];
        /* h_exp + e_k <= g: always a right shift by 4 or more. */
        sum += product_shift((int64_t)row->hz[n] * x[k], row->g + 4 - row->h_exp - es[k]);
    }
    return sum;
}

/* dx = S v omega as fx_scaled_t (fx_cov_update's physical units), one rounding per entry. */
static void correction_scaled(const int32_t v[N], bool v_small, fx_scaled_t omega, const int es[N],
                              fx_scaled_t dx[N])
{
    if (omega.m != 0 && v_small) {
        /* |v_i| < 2^30: normalising it first is an exact left shift (one CLZ), and the
         * product of two 30-bit mantissas has 59 or 60 bits: two constant shifts. The same
         * result as normalising the plain product. */
        for (int i = 0; i < N; i++) {
            const int32_t vi = v[i];
            if (vi == 0) {
                continue;
            }
            const int z = fx_clz32(vi < 0 ? (uint32_t)0 - (uint32_t)vi : (uint32_t)vi) - 2;
            const int64_t p = (int64_t)(vi * (1 << z)) * omega.m;
            const bool wide = p >= ((int64_t)1 << 59) || p <= -((int64_t)1 << 59);
            int64_t r = wide ? (p + HALF30) >> 30 : (p + ((int64_t)1 << 28)) >> 29;
            int shift = (wide ? 30 : 29) - z;
            if (r >= ((int64_t)1 << 30) || r <= -((int64_t)1 << 30)) {
                r /= 2; /* the rounding carried into bit 30: 2^30 halves exactly */
                shift++;
            }
            dx[i] = (fx_scaled_t){(int32_t)r, (int32_t)(es[i] - 30 + omega.e + shift)};
        }
    } else if (omega.m != 0) {
        for (int i = 0; i < N; i++) {
            dx[i] = scaled_from_product((int64_t)v[i] * omega.m, es[i] - 30 + omega.e);
        }
    }
}

/* After an update the diagonals only fell: a group whose largest one left [2^28, 2^30)
 * moves (usually none: update_rows moves them within its pass). */
static void renormalise(fx_cov_t *cov)
{
    int delta[FX_COV_GROUPS];
    bool moved = false;
    for (int grp = 0; grp < Q; grp++) {
        delta[grp] = group_delta(cov->m[grp][grp]);
        moved = moved || delta[grp] != 0;
    }
    int32_t quat_top = cov->m[Q][Q];
    for (int k = Q + 1; k < N; k++) {
        quat_top = cov->m[k][k] > quat_top ? cov->m[k][k] : quat_top;
    }
    delta[Q] = group_delta(quat_top);
    moved = moved || delta[Q] != 0;
    if (moved) {
        rescale(cov, delta, false);
    }
}

/* Inlined per row count (update_rows' switch), so that the products' loop has a constant
 * trip count: a runtime count cost ~39 instructions per entry on the M3, ~half of it loop
 * control. */
#if defined(__GNUC__)
#define ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define ALWAYS_INLINE inline
#endif

/* m_ij = (m_ij - round(sum_r v2_ir v2_jr / 2^32)) 2^-(d_i + d_j) on the upper triangle,
 * mirrored: the rank-`rows` update and the re-normalisation of the groups it moved. */
static ALWAYS_INLINE void subtract_products(fx_cov_t *cov, const int32_t v2[N][FX_COV_MAX_ROWS],
                                            const int d[N], const int rows)
{
    /* Rows past the last moved state need no shift at all (usually every row but the
     * gyro rows' rate states): their loop skips the test. */
    int last_moved = -1;
    for (int i = 0; i < N; i++) {
        last_moved = d[i] != 0 ? i : last_moved;
    }
    for (int i = 0; i < N; i++) {
        int32_t *row = cov->m[i];
        const int32_t *vi = v2[i];
        if (i > last_moved) {
            for (int j = i; j < N; j++) {
                const int32_t *vj = v2[j];
                int64_t acc = (int64_t)1 << 31; /* the rounding half of the high word */
                for (int r = 0; r < rows; r++) {
                    acc += (int64_t)vi[r] * vj[r];
                }
                const int32_t x = sub_saturate(row[j], (int32_t)(acc >> 32));
                row[j] = x;
                cov->m[j][i] = x;
            }
            continue;
        }
        for (int j = i; j < N; j++) {
            const int32_t *vj = v2[j];
            int64_t acc = (int64_t)1 << 31;
            for (int r = 0; r < rows; r++) {
                acc += (int64_t)vi[r] * vj[r];
            }
            int32_t x = sub_saturate(row[j], (int32_t)(acc >> 32));
            const int s = d[i] + d[j];
            if (s != 0) {
                x = scale_entry(x, -s);
            }
            row[j] = x;
            cov->m[j][i] = x;
        }
    }
}

/* dx = S sum_r v_r omega_r in each state's Q format. The omegas go to their largest
 * exponent first (a smaller one keeps its bits above the largest one's last), so that each
 * state's sum is one multiply-accumulate per row and one rounding: |w| < 2^30 and |v| < 2^30
 * (v_small) keep four products below 2^62, |v| < 2^31 below 2^63. */
static void correction_q(const int32_t v[FX_COV_MAX_ROWS][N], const fx_scaled_t omega[], int used,
                         bool v_small, const int es[N], const int frac[N], int32_t dx[N])
{
    int top = INT32_MIN;
    for (int r = 0; r < used; r++) {
        if (omega[r].m != 0) {
            top = omega[r].e > top ? omega[r].e : top;
        }
    }
    if (top == INT32_MIN) {
        /* No row applied, or every innovation exactly zero: no correction (and no shift
         * computed from the sentinel, which would overflow). */
        for (int i = 0; i < N; i++) {
            dx[i] = 0;
        }
        return;
    }
    int32_t w[FX_COV_MAX_ROWS];
    for (int r = 0; r < used; r++) {
        const int k = top - omega[r].e;
        w[r] = omega[r].m == 0 || k > 31 ? 0 : narrow_shift(omega[r].m, k);
    }
    for (int i = 0; i < N; i++) {
        int64_t acc = 0;
        for (int r = 0; r < used; r++) {
            acc += (int64_t)v[r][i] * w[r];
        }
        const int k = 30 - es[i] - top - frac[i];
        dx[i] = v_small ? fx_saturate(product_shift(acc, k)) : fx_saturate(fx_shift64(acc, -k));
    }
}

/* The rows of one update, in sequence (each from the covariance the previous ones left),
 * with the covariance written once: row r's u is M hs_r^T - sum_{p<r} v_p (v_p . hs_r), its
 * innovation the given one less sum_{p<r} (hs_r . v_p) omega_p, and m -= sum_r v_r v_r^T in
 * one pass. dx_scaled (rows == 1 only) or dx_q (frac per state) receives the correction. */
static int update_rows(fx_cov_t *cov, int rows, const int32_t (*h)[N], const int h_exp[],
                       const fx_scaled_t noise_var[], const fx_scaled_t innovation[],
                       const int frac[N], int32_t dx_q[N], fx_scaled_t dx_scaled[N])
{
    int es[N]; /* each state's group exponent */
    for (int k = 0; k < N; k++) {
        es[k] = cov->e[fx_cov_group(k)];
    }
    int32_t v[FX_COV_MAX_ROWS][N];
    fx_scaled_t omega[FX_COV_MAX_ROWS];
    bool v_small = true; /* every |v_i| < 2^30, as positive definiteness has it */
    int used = 0;
    rows = rows > FX_COV_MAX_ROWS ? FX_COV_MAX_ROWS : rows;
    for (int r = 0; r < rows; r++) {
        row_t row;
        if (!prepare_row(es, h[r], h_exp[r], &row)) {
            continue;
        }
        const int g = row.g;
        int64_t u[N];
        row_times_m(cov, &row, u);
        fx_scaled_t y = innovation[r];
        for (int p = 0; p < used; p++) {
            /* c = hs_r . v_p in units of 2^(g - 56); |c| < 2^(g + 2) real (|v| < 1 in m's
             * units, |hs| <= 4 2^g): the u term v c 2^(c.e - g) is below 2^33. */
            fx_scaled_t c = scaled_from_product(row_dot(&row, es, v[p]), g - 56);
            if (c.m == 0) {
                continue;
            }
            for (int i = 0; i < N; i++) {
                u[i] -= product_shift((int64_t)v[p][i] * c.m, g - c.e);
            }
            y = fx_scaled_add(y, fx_scaled_neg(fx_scaled_mul(c, omega[p])));
        }
        /* The bit length of max |u| from the OR of the magnitudes' ones' complements (one
         * less than |u| for negatives, which never needs the extra bit: -2^(30 + su)
         * narrows to -2^30). */
        uint64_t bits = 0;
        for (int i = 0; i < N; i++) {
            bits |= (uint64_t)(u[i] ^ (u[i] >> 63));
        }
        /* u_real = u 2^(g - 30); bring it to 30 bits: u32 2^(g - 30 + su). */
        int su = (64 - fx_clz64(bits)) - 30;
        su = su < 0 ? 0 : su;
        int32_t u32[N];
        uint32_t u_top = 0;
        for (int i = 0; i < N; i++) {
            /* |u| < 2^62: the half cannot overflow; |u| < 2^(30 + su) keeps the result
             * within 2^30 (rounding reaches 2^30 at most). */
            const int32_t x = narrow_shift(u[i], su);
            const uint32_t mag = x < 0 ? (uint32_t)0 - (uint32_t)x : (uint32_t)x;
            u_top = mag > u_top ? mag : u_top;
            u32[i] = x;
        }
        /* s = hs M_r hs^T + r_scaled, hs M_r hs^T = hpu 2^(2g - 56 + su); r enters scaled
         * coordinates unchanged (it is the measurement's own variance). */
        fx_scaled_t s = fx_scaled_add(scaled_from_product(row_dot(&row, es, u32), 2 * g - 56 + su),
                                      noise_var[r]);
        if (!(s.m > 0)) {
            continue;
        }
        fx_scaled_t rs = fx_rsqrt(s);
        /* v = u / sqrt(s) in m's Q1.30 units: v_i^2 <= M_ii (u_i^2 <= M_ii hs M hs^T) bounds
         * it by 2^30. The rounded product is monotone in |u_i| (a negative one rounds to no
         * larger a magnitude), so the largest |u| decides for the whole vector whether it is
         * so and every entry fits int32 unchecked. */
        int32_t *vr = v[used];
        const int v_shift = rs.e + g + su;
        const int k = -v_shift;
        if (k >= 1 && k <= 62 && product_shift((int64_t)u_top * rs.m, k) < ((int64_t)1 << 30)) {
            for (int i = 0; i < N; i++) {
                vr[i] = narrow_shift((int64_t)u32[i] * rs.m, k);
            }
        } else {
            for (int i = 0; i < N; i++) {
                vr[i] = fx_saturate(fx_shift64((int64_t)u32[i] * rs.m, v_shift));
                v_small = v_small && vr[i] < (1 << 30) && vr[i] > -(1 << 30);
            }
        }
        /* dx += S v omega with omega = innovation / sqrt(s), the whitened innovation. */
        omega[used] = fx_scaled_mul(y, rs);
        if (dx_scaled != NULL) {
            correction_scaled(vr, v_small, omega[used], es, dx_scaled);
        }
        used++;
    }
    if (dx_q != NULL) {
        correction_q((const int32_t(*)[N])v, omega, used, v_small, es, frac, dx_q);
    }
    if (used == 0) {
        return 0;
    }
    /* Sum_r v_ri^2 < 2^60 for every i (positive definiteness: the rows together reduce no
     * diagonal below zero) bounds every partial sum of sum_r (2 v_ri)(2 v_rj) by 2^62
     * (Cauchy-Schwarz), so one int64 accumulator holds the whole rank-`used` product. */
    int32_t v2[N][FX_COV_MAX_ROWS]; /* 2 v, by state */
    bool fast = v_small;
    for (int i = 0; i < N && fast; i++) {
        uint64_t sq = 0;
        for (int r = 0; r < used; r++) {
            v2[i][r] = 2 * v[r][i];
            sq += (uint64_t)((int64_t)v[r][i] * v[r][i]);
        }
        fast = sq < ((uint64_t)1 << 60);
    }
    int delta[FX_COV_GROUPS] = {0};
    if (!fast) {
        /* Only for a covariance that has already lost definiteness: per-row products,
         * saturated, then the usual re-normalisation. */
        for (int i = 0; i < N; i++) {
            for (int j = i; j < N; j++) {
                int64_t p = 0;
                for (int r = 0; r < used; r++) {
                    p += ((int64_t)v[r][i] * v[r][j] + HALF30) >> 30;
                }
                int32_t x = fx_saturate((int64_t)cov->m[i][j] - p);
                cov->m[i][j] = x;
                cov->m[j][i] = x;
            }
        }
        renormalise(cov);
        return used;
    }
    /* The new diagonals first, exactly as the pass will compute them, so that the groups
     * that fall below 2^28 move up within the pass (m'_ij = (m_ij - p_ij) 2^s_ij) and not
     * in a second pass over their rows and columns. The result is bit-identical to a pass
     * followed by rescale: for a single row, to the previous per-row code. */
    int32_t quat_top = 0;
    for (int i = 0; i < N; i++) {
        int64_t acc = (int64_t)1 << 31;
        for (int r = 0; r < used; r++) {
            acc += (int64_t)v2[i][r] * v2[i][r];
        }
        const int32_t diag = sub_saturate(cov->m[i][i], (int32_t)(acc >> 32));
        if (i < Q) {
            delta[i] = group_delta(diag);
        } else {
            quat_top = diag > quat_top ? diag : quat_top;
        }
    }
    delta[Q] = group_delta(quat_top);
    int d[N];
    for (int i = 0; i < N; i++) {
        d[i] = delta[fx_cov_group(i)];
    }
    switch (used) {
        case 1:
            subtract_products(cov, (const int32_t(*)[FX_COV_MAX_ROWS])v2, d, 1);
            break;
        case 2:
            subtract_products(cov, (const int32_t(*)[FX_COV_MAX_ROWS])v2, d, 2);
            break;
        case 3:
            subtract_products(cov, (const int32_t(*)[FX_COV_MAX_ROWS])v2, d, 3);
            break;
        default:
            subtract_products(cov, (const int32_t(*)[FX_COV_MAX_ROWS])v2, d, FX_COV_MAX_ROWS);
            break;
    }
    for (int g = 0; g < FX_COV_GROUPS; g++) {
        cov->e[g] += delta[g];
    }
    return used;
}

bool fx_cov_update(fx_cov_t *cov, const int32_t h[N], int h_exp, fx_scaled_t noise_var,
                   fx_scaled_t innovation, fx_scaled_t dx[N])
{
    for (int i = 0; i < N; i++) {
        dx[i] = SCALED_ZERO;
    }
    const int32_t(*rows)[N] = (const int32_t(*)[N])h;
    return update_rows(cov, 1, rows, &h_exp, &noise_var, &innovation, NULL, NULL, dx) == 1;
}

int fx_cov_update_rows(fx_cov_t *cov, int rows, const int32_t h[][FX_COV_N], const int h_exp[],
                       const fx_scaled_t noise_var[], const fx_scaled_t innovation[],
                       const int frac[FX_COV_N], int32_t dx[FX_COV_N])
{
    return update_rows(cov, rows, h, h_exp, noise_var, innovation, frac, dx, NULL);
}
