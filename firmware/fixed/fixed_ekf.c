#include "armpose/fixed/fixed_ekf.h"

#include "armpose/fixed/fixed_math.h"

#define N FX_COV_N
#define ONE FX_ONE_UNIT

static const fx_scaled_t SCALED_ZERO = {0, FX_SCALED_ZERO_EXP};
static const fx_scaled_t SCALED_ONE = {1 << 29, -29};

void fx_ekf_process_noise_from_float(fx_ekf_process_noise_t *noise,
                                     const ekf_process_noise_t *source)
{
    /* Squared in double: the float build squares in float, a rounding the 30-bit mantissa
     * need not inherit. */
    double tau = (double)source->rate_time_constant_s;
    double sigma = (double)source->rate_sigma_radps;
    double walk = (double)source->bias_walk_radps_rthz;
    double qwalk = (double)source->quat_walk_rthz;
    noise->inverse_time_constant = fx_scaled_from_double(1.0 / tau);
    noise->rate_sigma_sq = fx_scaled_from_double(sigma * sigma);
    noise->bias_walk_sq = fx_scaled_from_double(walk * walk);
    noise->quat_walk_sq = fx_scaled_from_double(qwalk * qwalk);
}

void fx_ekf_init(fx_ekf_t *ekf, fx_quat_t attitude, fx_scaled_t rate_var, fx_scaled_t bias_var,
                 fx_scaled_t quat_var)
{
    for (int i = 0; i < 3; i++) {
        ekf->rate[i] = 0;
        ekf->bias[i] = 0;
    }
    ekf->q = attitude;
    fx_cov_init(&ekf->cov, rate_var, bias_var, quat_var);
    /* No process model until the first fx_ekf_predict_rate: zero, not garbage, if misused
     * (as ekf.c). */
    ekf->cached_dt = 0;
    ekf->rate_decay = ONE;
    ekf->rate_var = SCALED_ZERO;
    ekf->bias_var = SCALED_ZERO;
    ekf->quat_var = SCALED_ZERO;
}

/* Off the 1 kHz path (fx_exp_neg's range reduction divides in 64 bits): only when dt
 * changes. */
static void cache_process_model(fx_ekf_t *ekf, const fx_ekf_process_noise_t *noise, fx_time_t dt)
{
    fx_scaled_t dt_s = fx_scaled_from_q(dt, FX_TIME_FRAC);
    int32_t x = fx_scaled_to_q(fx_scaled_mul(dt_s, noise->inverse_time_constant), FX_RATE_FRAC);
    fx_unit_t decay = fx_exp_neg(x);
    /* 1 - a^2 as (1 - a)(1 + a), exact in Q2.60: 1 - a*a rounded first would keep only the
     * ~21 bits of 1 - a^2 ~ 4e-3 that survive the cancellation. */
    int64_t one_minus_decay_sq = (int64_t)(ONE - decay) * ((int64_t)ONE + decay);
    ekf->cached_dt = dt;
    ekf->rate_decay = decay;
    ekf->rate_var =
        fx_scaled_mul(noise->rate_sigma_sq, fx_scaled_from_int64(one_minus_decay_sq, -60));
    ekf->bias_var = fx_scaled_mul(noise->bias_walk_sq, dt_s);
    ekf->quat_var = fx_scaled_mul(noise->quat_walk_sq, dt_s);
}

void fx_ekf_predict_rate(fx_ekf_t *ekf, const fx_ekf_process_noise_t *noise, fx_time_t dt)
{
    if (dt != ekf->cached_dt) {
        cache_process_model(ekf, noise, dt);
    }
    for (int i = 0; i < 3; i++) {
        ekf->rate[i] = fx_mul_unit(ekf->rate[i], ekf->rate_decay);
    }
    fx_cov_predict_rate(&ekf->cov, ekf->rate_decay, ekf->rate_var, ekf->bias_var);
}

void fx_ekf_propagate_attitude(fx_ekf_t *ekf, fx_time_t dt)
{
    /* Q5.26 rad/s times Q1.30 s is Q56: 27 bits down to the Q2.29 rotation vector. */
    const fx_vec3_t rotation = {fx_mul(ekf->rate[0], dt, 27), fx_mul(ekf->rate[1], dt, 27),
                                fx_mul(ekf->rate[2], dt, 27)};
    fx_quat_t dq = fx_quat_from_rotation_vector(rotation);
    fx_cov_propagate(&ekf->cov, ekf->q, dq, (fx_time_t)fx_round_shift(dt, 1), ekf->quat_var);
    ekf->q = fx_quat_multiply(ekf->q, dq);
}

static void quat_to_array(fx_quat_t q, int32_t a[4])
{
    a[0] = q.w;
    a[1] = q.x;
    a[2] = q.y;
    a[3] = q.z;
}

/* fx_scaled_from_int64 for |x| < 2^62, inline for the per-row innovations. */
static inline fx_scaled_t innovation_scaled(int64_t x, int e)
{
    if (x == 0) {
        return SCALED_ZERO;
    }
    const uint64_t magnitude = x > 0 ? (uint64_t)x : (uint64_t)0 - (uint64_t)x;
    const int shift = (64 - fx_clz64(magnitude)) - 30;
    if (shift <= 0) {
        return (fx_scaled_t){(int32_t)x * (1 << -shift), (int32_t)(e + shift)};
    }
    int64_t r = (x + ((int64_t)1 << (shift - 1))) >> shift;
    int rs = shift;
    if (r >= ((int64_t)1 << 30) || r <= -((int64_t)1 << 30)) {
        r /= 2; /* the rounding carried into bit 30: 2^30 halves exactly */
        rs++;
    }
    return (fx_scaled_t){(int32_t)r, (int32_t)(e + rs)};
}

/* Each state's Q format, for fx_cov_update_rows' corrections. */
static const int STATE_FRAC[N] = {FX_RATE_FRAC, FX_RATE_FRAC, FX_RATE_FRAC, FX_RATE_FRAC,
                                  FX_RATE_FRAC, FX_RATE_FRAC, FX_UNIT_FRAC, FX_UNIT_FRAC,
                                  FX_UNIT_FRAC, FX_UNIT_FRAC};

/* x += dx, dx in STATE_FRAC. */
static void apply_correction(fx_ekf_t *ekf, const int32_t dx[N])
{
    for (int i = 0; i < 3; i++) {
        ekf->rate[i] = fx_add(ekf->rate[i], dx[FX_COV_RATE + i]);
        ekf->bias[i] = fx_add(ekf->bias[i], dx[FX_COV_BIAS + i]);
    }
    ekf->q.w = fx_add(ekf->q.w, dx[FX_COV_QUAT]);
    ekf->q.x = fx_add(ekf->q.x, dx[FX_COV_QUAT + 1]);
    ekf->q.y = fx_add(ekf->q.y, dx[FX_COV_QUAT + 2]);
    ekf->q.z = fx_add(ekf->q.z, dx[FX_COV_QUAT + 3]);
}

void fx_ekf_update_gyro(fx_ekf_t *ekf, fx_vec3_t gyro, fx_scaled_t variance, const bool use_axis[3])
{
    const int32_t z[3] = {gyro.x, gyro.y, gyro.z};
    int32_t h[3][N] = {{0}};
    int h_exp[3];
    fx_scaled_t noise[3], innovation[3];
    int rows = 0;
    for (int i = 0; i < 3; i++) {
        if (!use_axis[i]) {
            continue;
        }
        /* h = e_rate + e_bias: exact powers of two, no rounding in h S. */
        h[rows][FX_COV_RATE + i] = ONE;
        h[rows][FX_COV_BIAS + i] = ONE;
        h_exp[rows] = 0;
        noise[rows] = variance;
        /* From the state before the update: fx_cov_update_rows chains the rows (sequential
         * rows are ekf.c's batch). */
        innovation[rows] =
            innovation_scaled((int64_t)z[i] - ekf->rate[i] - ekf->bias[i], -FX_RATE_FRAC);
        rows++;
    }
    if (rows == 0) {
        return;
    }
    int32_t dx[N];
    if (fx_cov_update_rows(&ekf->cov, rows, (const int32_t(*)[N])h, h_exp, noise, innovation,
                           STATE_FRAC, dx) > 0) {
        apply_correction(ekf, dx);
        /* The correction reaches the quaternion through its covariance with the rate,
         * which long steps with an axis left out make large: renormalised here, the next
         * products of its components (the attitude update's L(Q*), the propagation's) see
         * a unit quaternion, never one at the format's rails. */
        ekf->q = fx_quat_normalise(ekf->q);
    }
}

static fx_quat_t quat_negate(fx_quat_t q)
{
    return (fx_quat_t){fx_neg(q.w), fx_neg(q.x), fx_neg(q.y), fx_neg(q.z)};
}

void fx_ekf_update_attitude(fx_ekf_t *ekf, fx_quat_t attitude, fx_scaled_t variance)
{
    if (fx_quat_dot(attitude, ekf->q) < 0) {
        attitude = quat_negate(attitude);
    }
    int32_t z[4];
    quat_to_array(attitude, z);
    int32_t x[4];
    quat_to_array(ekf->q, x);
    int32_t h[4][N] = {{0}};
    int h_exp[4];
    fx_scaled_t noise[4], innovation[4];
    for (int j = 0; j < 4; j++) {
        h[j][FX_COV_QUAT + j] = ONE;
        h_exp[j] = 0;
        noise[j] = variance;
        /* The difference of two Q1.30 components is exact in int64. */
        innovation[j] = innovation_scaled((int64_t)z[j] - x[j], -FX_UNIT_FRAC);
    }
    int32_t dx[N];
    if (fx_cov_update_rows(&ekf->cov, 4, (const int32_t(*)[N])h, h_exp, noise, innovation,
                           STATE_FRAC, dx) > 0) {
        apply_correction(ekf, dx);
    }
    ekf->q = fx_quat_normalise(ekf->q);
}

bool fx_ekf_update_attitude_information(fx_ekf_t *ekf, fx_quat_t attitude,
                                        const int32_t information[3][3], int information_exp)
{
    int32_t a[FX_SOLVE_MAX][FX_SOLVE_MAX] = {{0}};
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            a[i][j] = information[i][j];
        }
    }
    int32_t c[FX_SOLVE_MAX][FX_SOLVE_MAX];
    fx_scaled_t inv_pivot[FX_SOLVE_MAX];
    int c_exp;
    if (!fx_cholesky(3, (const int32_t(*)[FX_SOLVE_MAX])a, information_exp, c, inv_pivot, &c_exp)) {
        return false;
    }
    const fx_quat_t q = ekf->q;
    /* vec(Q* q) with a positive scalar part: the relative rotation's short way round. */
    if (fx_quat_dot(q, attitude) < 0) {
        attitude = quat_negate(attitude);
    }
    /* Rows 1-3 of L(Q*), linearised at the state before the update: vec(Q* Q') = m Q'. */
    const int32_t m[3][4] = {
        {-q.x, q.w, q.z, -q.y},
        {-q.y, -q.z, q.w, q.x},
        {-q.z, q.y, -q.x, q.w},
    };
    /* Rows h_i = (C^T m)_i, each on its own exponent with its largest entry in
     * [2^29, 2^30]: the information's axes differ by ~20x in C (wrist against gravity), and
     * a shared exponent would leave the weak row that many bits fewer. */
    int32_t h[3][4];
    int h_exp[3];
    for (int i = 0; i < 3; i++) {
        /* Q2.60 of 2^c_exp: |c| <= 1 and |m| <= 1, three terms, no overflow. */
        int64_t row[4];
        uint64_t top = 0;
        for (int j = 0; j < 4; j++) {
            int64_t sum = 0;
            for (int k = i; k < 3; k++) {
                sum += (int64_t)c[k][i] * m[k][j];
            }
            row[j] = sum;
            uint64_t mag = sum < 0 ? (uint64_t)0 - (uint64_t)sum : (uint64_t)sum;
            top = mag > top ? mag : top;
        }
        if (top == 0) {
            return false; /* nothing applied yet: the filter untouched */
        }
        int shift = (64 - fx_clz64(top)) - 30;
        for (int j = 0; j < 4; j++) {
            h[i][j] = fx_saturate(fx_shift64(row[j], -shift));
        }
        h_exp[i] = c_exp - 30 + shift;
    }
    int32_t z[4];
    quat_to_array(attitude, z);
    int32_t x[4];
    quat_to_array(ekf->q, x);
    int32_t rows[3][N] = {{0}};
    fx_scaled_t noise[3], innovation[3];
    for (int i = 0; i < 3; i++) {
        /* z_i - h_i x = h_i (attitude - x), since z = C^T m attitude: the difference is
         * exact, where z and h x separately would cancel to a thousandth of each. Products
         * in Q58 so that four of them cannot overflow whatever the state. From the state
         * before the update: fx_cov_update_rows chains the rows. */
        int64_t sum = 0;
        for (int j = 0; j < 4; j++) {
            rows[i][FX_COV_QUAT + j] = h[i][j];
            sum += fx_round_shift((int64_t)h[i][j] * ((int64_t)z[j] - x[j]), 2);
        }
        /* Unit noise keeps s >= 1 for a nonzero row of a positive definite P: a refusal
         * would need a covariance that has already lost definiteness. */
        noise[i] = SCALED_ONE;
        innovation[i] = innovation_scaled(sum, h_exp[i] - 58);
    }
    int32_t dx[N];
    const int applied_rows = fx_cov_update_rows(&ekf->cov, 3, (const int32_t(*)[N])rows, h_exp,
                                                noise, innovation, STATE_FRAC, dx);
    if (applied_rows > 0) {
        apply_correction(ekf, dx);
    }
    const bool applied = applied_rows == 3;
    ekf->q = fx_quat_normalise(ekf->q);
    return applied;
}

void fx_ekf_normalise_attitude(fx_ekf_t *ekf)
{
    ekf->q = fx_quat_normalise(ekf->q);
}

bool fx_ekf_attitude_in_range(const fx_ekf_t *ekf)
{
    const int32_t q[4] = {ekf->q.w, ekf->q.x, ekf->q.y, ekf->q.z};
    uint64_t norm_sq = 0; /* Q58: each square shifted by 2, four cannot overflow */
    for (int i = 0; i < 4; i++) {
        if (q[i] == INT32_MIN || q[i] == INT32_MAX) {
            return false;
        }
        norm_sq += (uint64_t)((int64_t)q[i] * q[i]) >> 2;
    }
    const uint64_t one = (uint64_t)1 << 58;
    return norm_sq >= one / 2 && norm_sq <= one + one / 2;
}
