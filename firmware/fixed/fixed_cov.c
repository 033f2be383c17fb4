#include "fixed_cov.h"

#include "fixed_math.h"

#define N FX_COV_N

int fx_cov_group(int i)
{
    return i < FX_COV_QUAT ? i : FX_COV_QUAT;
}

/* Writes w (int64, in the current exponents) back into m with each group's exponent moved
 * so that its largest diagonal lands in [2^28, 2^30), from the upper triangle only. */
static void commit(fx_cov_t *cov, int64_t w[N][N])
{
    int delta[FX_COV_GROUPS];
    for (int g = 0; g < FX_COV_GROUPS; g++) {
        int64_t top = 0;
        for (int i = 0; i < N; i++) {
            if (fx_cov_group(i) == g && w[i][i] > top) {
                top = w[i][i];
            }
        }
        if (top <= 0) {
            /* Only a non-positive diagonal: nothing to scale by, leave it to be seen. */
            delta[g] = 0;
            continue;
        }
        int bits = 64 - fx_clz64((uint64_t)top);
        /* floor((bits - 29) / 2): bits - 2 delta is 29 or 30. */
        delta[g] = (bits - 29) >> 1;
        cov->e[g] += delta[g];
    }
    for (int i = 0; i < N; i++) {
        int di = delta[fx_cov_group(i)];
        for (int j = i; j < N; j++) {
            int32_t v = fx_saturate(fx_shift64(w[i][j], -(di + delta[fx_cov_group(j)])));
            cov->m[i][j] = v;
            cov->m[j][i] = v;
        }
    }
}

static void widen(const fx_cov_t *cov, int64_t w[N][N])
{
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++) {
            w[i][j] = cov->m[i][j];
        }
    }
}

/* A variance in the raw units of state i's diagonal, 2^(2 e - 30). */
static int64_t diagonal_units(const fx_cov_t *cov, int i, fx_scaled_t var)
{
    if (var.m == 0) {
        return 0;
    }
    int s = var.e + 30 - 2 * cov->e[fx_cov_group(i)];
    return fx_shift64(var.m, s < -64 ? -64 : s);
}

void fx_cov_init(fx_cov_t *cov, fx_scaled_t rate_var, fx_scaled_t bias_var, fx_scaled_t quat_var)
{
    int64_t w[N][N];
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++) {
            w[i][j] = 0;
        }
    }
    for (int g = 0; g < FX_COV_GROUPS; g++) {
        cov->e[g] = 0;
    }
    for (int i = 0; i < N; i++) {
        fx_scaled_t var = i < FX_COV_BIAS ? rate_var : i < FX_COV_QUAT ? bias_var : quat_var;
        /* Start each exponent at the variance's own, so that the first commit only trims. */
        cov->e[fx_cov_group(i)] = (var.e + 30) / 2;
        w[i][i] = diagonal_units(cov, i, var);
    }
    commit(cov, w);
}

fx_scaled_t fx_cov_get(const fx_cov_t *cov, int i, int j)
{
    return fx_scaled_from_int64(cov->m[i][j],
                                cov->e[fx_cov_group(i)] + cov->e[fx_cov_group(j)] - 30);
}

void fx_cov_predict_rate(fx_cov_t *cov, fx_unit_t decay, fx_scaled_t rate_var, fx_scaled_t bias_var)
{
    int64_t w[N][N];
    widen(cov, w);
    for (int r = FX_COV_RATE; r < FX_COV_RATE + 3; r++) {
        for (int j = 0; j < N; j++) {
            w[r][j] = fx_round_shift(w[r][j] * decay, 30);
            w[j][r] = fx_round_shift(w[j][r] * decay, 30);
        }
    }
    for (int i = 0; i < 3; i++) {
        w[FX_COV_RATE + i][FX_COV_RATE + i] += diagonal_units(cov, FX_COV_RATE + i, rate_var);
        w[FX_COV_BIAS + i][FX_COV_BIAS + i] += diagonal_units(cov, FX_COV_BIAS + i, bias_var);
    }
    commit(cov, w);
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
    int32_t b[4][3];
    int b_shift[3]; /* product m * b to Q1.30 units: a shift by this */
    for (int r = 0; r < 4; r++) {
        for (int k = 0; k < 3; k++) {
            b[r][k] = fx_mul_unit(hn, lq[r][k]);
        }
    }
    for (int k = 0; k < 3; k++) {
        b_shift[k] = cov->e[fx_cov_group(FX_COV_RATE + k)] - cov->e[FX_COV_QUAT] - hb - 30;
    }
    const int32_t rm[4][4] = {
        {dq.w, -dq.x, -dq.y, -dq.z},
        {dq.x, dq.w, dq.z, -dq.y},
        {dq.y, -dq.z, dq.w, dq.x},
        {dq.z, dq.y, -dq.x, dq.w},
    };
    const int32_t(*m)[N] = (const int32_t(*)[N])cov->m;

    /* t = P[:, rate] B'^T + P[:, quat] Rm^T for every row: [X; Y] for rows 0-5, W for 6-9.
     * Saturated to int32: positive definiteness bounds them by ~2^31 after the step. */
    int32_t t[N][4];
    for (int i = 0; i < N; i++) {
        for (int r = 0; r < 4; r++) {
            int64_t sum = 0;
            for (int k = 0; k < 3; k++) {
                sum += fx_shift64((int64_t)m[i][FX_COV_RATE + k] * b[r][k], b_shift[k]);
            }
            for (int k = 0; k < 4; k++) {
                sum += fx_round_shift((int64_t)m[i][FX_COV_QUAT + k] * rm[r][k], 30);
            }
            t[i][r] = fx_saturate(sum);
        }
    }
    int64_t w[N][N];
    widen(cov, w);
    for (int r = 0; r < 4; r++) {
        for (int c = r; c < 4; c++) {
            int64_t sum = 0;
            for (int k = 0; k < 3; k++) {
                sum += fx_shift64((int64_t)b[r][k] * t[FX_COV_RATE + k][c], b_shift[k]);
            }
            for (int k = 0; k < 4; k++) {
                sum += fx_round_shift((int64_t)rm[r][k] * t[FX_COV_QUAT + k][c], 30);
            }
            w[FX_COV_QUAT + r][FX_COV_QUAT + c] = sum;
        }
        w[FX_COV_QUAT + r][FX_COV_QUAT + r] += diagonal_units(cov, FX_COV_QUAT, quat_var);
    }
    for (int i = 0; i < FX_COV_QUAT; i++) {
        for (int r = 0; r < 4; r++) {
            w[i][FX_COV_QUAT + r] = t[i][r];
        }
    }
    commit(cov, w);
}

bool fx_cov_update(fx_cov_t *cov, const int32_t h[N], int h_exp, fx_scaled_t noise_var,
                   fx_scaled_t innovation, fx_scaled_t dx[N])
{
    for (int i = 0; i < N; i++) {
        dx[i] = (fx_scaled_t){0, FX_SCALED_ZERO_EXP};
    }
    /* The row in scaled coordinates, hs = h S, on a common exponent g, the largest of
     * h_exp + e_k: hs_k = h_k 2^(h_exp + e_k - g) 2^(g - 30). */
    int g = INT32_MIN;
    for (int k = 0; k < N; k++) {
        int ek = h_exp + cov->e[fx_cov_group(k)];
        if (h[k] != 0 && ek > g) {
            g = ek;
        }
    }
    if (g == INT32_MIN) {
        return false;
    }
    /* Each product h_k m_ik goes to the common exponent on its own (4 bits below Q1.30, so
     * that the ten-term sum cannot overflow): shifting h to the common exponent first would
     * drop the low-variance states' bits, which a near-singular M amplifies. */
    int hs_shift[N];
    for (int k = 0; k < N; k++) {
        hs_shift[k] = h_exp + cov->e[fx_cov_group(k)] - g - 4;
    }
    int64_t u[N];
    int64_t top = 0;
    for (int i = 0; i < N; i++) {
        int64_t sum = 0;
        for (int k = 0; k < N; k++) {
            if (h[k] != 0) {
                sum += fx_shift64((int64_t)cov->m[i][k] * h[k], hs_shift[k]);
            }
        }
        u[i] = fx_round_shift(sum, 26);
        int64_t mag = u[i] < 0 ? -u[i] : u[i];
        top = mag > top ? mag : top;
    }
    /* u_real = u 2^(g - 30); bring it to 31 bits: u32 2^(g - 30 + su). */
    int su = top > 0 ? (64 - fx_clz64((uint64_t)top)) - 30 : 0;
    su = su < 0 ? 0 : su;
    int32_t u32[N];
    int64_t hpu = 0;
    for (int i = 0; i < N; i++) {
        u32[i] = fx_saturate(fx_round_shift(u[i], su));
        if (h[i] != 0) {
            hpu += fx_shift64((int64_t)h[i] * u32[i], hs_shift[i]);
        }
    }
    /* s = hs M hs^T + r_scaled with hs M hs^T = hpu 2^(2g - 56 + su); r enters scaled
     * coordinates unchanged (it is the measurement's own variance). */
    fx_scaled_t s = fx_scaled_add(fx_scaled_from_int64(hpu, 2 * g - 56 + su), noise_var);
    if (!(s.m > 0)) {
        return false;
    }
    fx_scaled_t rs = fx_rsqrt(s);
    /* v = u / sqrt(s) in m's Q1.30 units: v_i^2 <= M_ii bounds it by 2^30. */
    int32_t v[N];
    for (int i = 0; i < N; i++) {
        v[i] = fx_saturate(fx_shift64((int64_t)u32[i] * rs.m, rs.e + g + su));
    }
    int64_t w[N][N];
    widen(cov, w);
    for (int i = 0; i < N; i++) {
        for (int j = i; j < N; j++) {
            w[i][j] -= fx_round_shift((int64_t)v[i] * v[j], 30);
        }
    }
    /* dx = S v innovation / sqrt(s). */
    fx_scaled_t omega = fx_scaled_mul(innovation, rs);
    for (int i = 0; i < N; i++) {
        dx[i] = fx_scaled_mul(fx_scaled_from_int64(v[i], cov->e[fx_cov_group(i)] - 30), omega);
    }
    commit(cov, w);
    return true;
}
