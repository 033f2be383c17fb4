#include "ekf.h"

#include <math.h>

#define N EKF_STATE_SIZE

static void set_attitude(ekf_t *ekf, quat_t q)
{
    ekf->x[EKF_QUAT + 0] = q.w;
    ekf->x[EKF_QUAT + 1] = q.x;
    ekf->x[EKF_QUAT + 2] = q.y;
    ekf->x[EKF_QUAT + 3] = q.z;
}

void ekf_init(ekf_t *ekf, quat_t attitude, float rate_var, float bias_var, float quat_var)
{
    for (int i = 0; i < N; i++) {
        ekf->x[i] = 0.0f;
        for (int j = 0; j < N; j++) {
            ekf->p[i][j] = 0.0f;
        }
    }
    set_attitude(ekf, attitude);
    for (int i = 0; i < 3; i++) {
        ekf->p[EKF_RATE + i][EKF_RATE + i] = rate_var;
        ekf->p[EKF_BIAS + i][EKF_BIAS + i] = bias_var;
    }
    for (int i = 0; i < 4; i++) {
        ekf->p[EKF_QUAT + i][EKF_QUAT + i] = quat_var;
    }
    /* No process model until the first ekf_predict_rate: zero, not garbage, if misused. */
    ekf->cached_dt_s = 0.0f;
    ekf->rate_decay = 1.0f;
    ekf->rate_var = 0.0f;
    ekf->bias_var = 0.0f;
    ekf->quat_var = 0.0f;
}

static void mirror_upper(float p[N][N])
{
    for (int r = 1; r < N; r++) {
        for (int c = 0; c < r; c++) {
            p[r][c] = p[c][r];
        }
    }
}

static void cache_process_model(ekf_t *ekf, const ekf_process_noise_t *noise, float dt_s)
{
    float decay = expf(-dt_s / noise->rate_time_constant_s);
    float rate_var = noise->rate_sigma_radps * noise->rate_sigma_radps;
    ekf->cached_dt_s = dt_s;
    ekf->rate_decay = decay;
    /* Discrete Gauss-Markov keeping the stationary variance sigma^2. */
    ekf->rate_var = rate_var * (1.0f - decay * decay);
    ekf->bias_var = noise->bias_walk_radps_rthz * noise->bias_walk_radps_rthz * dt_s;
    ekf->quat_var = noise->quat_walk_rthz * noise->quat_walk_rthz * dt_s;
}

void ekf_predict_rate(ekf_t *ekf, const ekf_process_noise_t *noise, float dt_s)
{
    if (dt_s != ekf->cached_dt_s) {
        cache_process_model(ekf, noise, dt_s);
    }
    float a = ekf->rate_decay;
    float (*p)[N] = ekf->p;
    for (int i = 0; i < 3; i++) {
        ekf->x[EKF_RATE + i] *= a;
        for (int j = 0; j < N; j++) {
            p[EKF_RATE + i][j] *= a;
            p[j][EKF_RATE + i] *= a;
        }
        p[EKF_RATE + i][EKF_RATE + i] += ekf->rate_var;
        p[EKF_BIAS + i][EKF_BIAS + i] += ekf->bias_var;
    }
}

/* F = [[I, 0, 0], [0, I, 0], [B, 0, M]] with B = dt/2 L(Q)[:, 1:] and M = Rm(dq)
 * (DESIGN.md 2.14). P' = F P F^T + Qd by blocks (R rate, B bias, Q quaternion):
 *   P'RQ = X, P'BQ = PBR B^T + PBQ M^T, P'QQ = B X + M W, the rest unchanged,
 * with X = PRR B^T + PRQ M^T and W = PQR B^T + PQQ M^T. A dense product would cost four
 * times as much: F is mostly identity or zero. */
void ekf_propagate_attitude(ekf_t *ekf, float dt_s)
{
    float *x = ekf->x;
    float (*p)[N] = ekf->p;
    quat_t q = {x[EKF_QUAT], x[EKF_QUAT + 1], x[EKF_QUAT + 2], x[EKF_QUAT + 3]};
    vec3_t rate = {x[EKF_RATE], x[EKF_RATE + 1], x[EKF_RATE + 2]};
    quat_t dq = quat_from_rotation_vector(vec3_scale(rate, dt_s));

    float h = 0.5f * dt_s;
    /* Row j of B: d(Q * [1, h Omega])_j / d Omega. */
    const float b[4][3] = {
        {-h * q.x, -h * q.y, -h * q.z},
        {h * q.w, -h * q.z, h * q.y},
        {h * q.z, h * q.w, -h * q.x},
        {-h * q.y, h * q.x, h * q.w},
    };
    /* Rm(dq): Q * dq = Rm(dq) Q. */
    const float m[4][4] = {
        {dq.w, -dq.x, -dq.y, -dq.z},
        {dq.x, dq.w, dq.z, -dq.y},
        {dq.y, -dq.z, dq.w, dq.x},
        {dq.z, dq.y, -dq.x, dq.w},
    };

    /* Rows 0-5 against Q: [X; Y] = P[0:6, 0:3] B^T + P[0:6, 6:10] M^T; rows 6-9: W. */
    float xy[6][4], w[4][4];
    for (int i = 0; i < 6; i++) {
        for (int r = 0; r < 4; r++) {
            float sum = 0.0f;
            for (int k = 0; k < 3; k++) {
                sum += p[i][EKF_RATE + k] * b[r][k];
            }
            for (int k = 0; k < 4; k++) {
                sum += p[i][EKF_QUAT + k] * m[r][k];
            }
            xy[i][r] = sum;
        }
    }
    for (int i = 0; i < 4; i++) {
        for (int r = 0; r < 4; r++) {
            float sum = 0.0f;
            for (int k = 0; k < 3; k++) {
                sum += p[EKF_QUAT + i][EKF_RATE + k] * b[r][k];
            }
            for (int k = 0; k < 4; k++) {
                sum += p[EKF_QUAT + i][EKF_QUAT + k] * m[r][k];
            }
            w[i][r] = sum;
        }
    }
    /* P'QQ = B X + M W, upper triangle. */
    for (int r = 0; r < 4; r++) {
        for (int c = r; c < 4; c++) {
            float sum = 0.0f;
            for (int k = 0; k < 3; k++) {
                sum += b[r][k] * xy[EKF_RATE + k][c];
            }
            for (int k = 0; k < 4; k++) {
                sum += m[r][k] * w[k][c];
            }
            p[EKF_QUAT + r][EKF_QUAT + c] = sum;
        }
        p[EKF_QUAT + r][EKF_QUAT + r] += ekf->quat_var;
    }
    for (int i = 0; i < 6; i++) {
        for (int r = 0; r < 4; r++) {
            p[i][EKF_QUAT + r] = xy[i][r];
        }
    }
    mirror_upper(p);

    set_attitude(ekf, quat_multiply(q, dq));
}

/* x += K innovation, P -= K (P h)^T with K = P h / s, for one scalar measurement with
 * ph = P h and s = h P h^T + r. P' is symmetric by construction: only the upper triangle is
 * updated, the caller mirrors it once after the last row. */
static void apply_scalar_gain(ekf_t *ekf, const float ph[N], float s, float innovation)
{
    float (*p)[N] = ekf->p;
    float inv_s = 1.0f / s;
    for (int k = 0; k < N; k++) {
        ekf->x[k] += ph[k] * inv_s * innovation;
    }
    for (int r = 0; r < N; r++) {
        float kr = ph[r] * inv_s;
        for (int c = r; c < N; c++) {
            p[r][c] -= kr * ph[c];
        }
    }
}

/* Scalar update with h = e_i (+ e_j when j >= 0): P h is a column sum, read from the upper
 * triangle. */
static void scalar_update(ekf_t *ekf, int i, int j, float innovation, float variance)
{
    float (*p)[N] = ekf->p;
    float ph[N];
    for (int k = 0; k < N; k++) {
        ph[k] = k <= i ? p[k][i] : p[i][k];
    }
    if (j >= 0) {
        for (int k = 0; k < N; k++) {
            ph[k] += k <= j ? p[k][j] : p[j][k];
        }
    }
    apply_scalar_gain(ekf, ph, ph[i] + (j >= 0 ? ph[j] : 0.0f) + variance, innovation);
}

void ekf_update_gyro(ekf_t *ekf, vec3_t gyro_radps, float variance, const bool use_axis[3])
{
    const float z[3] = {gyro_radps.x, gyro_radps.y, gyro_radps.z};
    for (int i = 0; i < 3; i++) {
        if (use_axis[i]) {
            float innovation = z[i] - ekf->x[EKF_RATE + i] - ekf->x[EKF_BIAS + i];
            scalar_update(ekf, EKF_RATE + i, EKF_BIAS + i, innovation, variance);
        }
    }
    mirror_upper(ekf->p);
}

void ekf_update_attitude(ekf_t *ekf, quat_t attitude, float variance)
{
    if (quat_dot(attitude, ekf_attitude(ekf)) < 0.0f) {
        attitude = (quat_t){-attitude.w, -attitude.x, -attitude.y, -attitude.z};
    }
    const float z[4] = {attitude.w, attitude.x, attitude.y, attitude.z};
    for (int i = 0; i < 4; i++) {
        scalar_update(ekf, EKF_QUAT + i, -1, z[i] - ekf->x[EKF_QUAT + i], variance);
    }
    mirror_upper(ekf->p);
    set_attitude(ekf, quat_normalise(ekf_attitude(ekf)));
}

/* Lower-triangular c with c c^T = a, for a symmetric 3x3 a; false unless positive definite. */
static bool cholesky3(float a[3][3], float c[3][3])
{
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j <= i; j++) {
            float sum = a[i][j];
            for (int k = 0; k < j; k++) {
                sum -= c[i][k] * c[j][k];
            }
            if (i == j) {
                if (!(sum > 0.0f)) {
                    return false;
                }
                c[i][i] = sqrtf(sum);
            } else {
                c[i][j] = sum / c[j][j];
            }
        }
        for (int j = i + 1; j < 3; j++) {
            c[i][j] = 0.0f;
        }
    }
    return true;
}

/* Scalar update with unit noise and h nonzero on the quaternion only. */
static void quaternion_row_update(ekf_t *ekf, const float h[4], float innovation)
{
    float (*p)[N] = ekf->p;
    float ph[N];
    for (int k = 0; k < N; k++) {
        float sum = 0.0f;
        for (int j = 0; j < 4; j++) {
            int col = EKF_QUAT + j;
            sum += h[j] * (k <= col ? p[k][col] : p[col][k]);
        }
        ph[k] = sum;
    }
    float s = 1.0f;
    for (int j = 0; j < 4; j++) {
        s += h[j] * ph[EKF_QUAT + j];
    }
    apply_scalar_gain(ekf, ph, s, innovation);
}

bool ekf_update_attitude_information(ekf_t *ekf, quat_t attitude, float information[3][3])
{
    float c[3][3];
    if (!cholesky3(information, c)) {
        return false;
    }
    quat_t q = ekf_attitude(ekf);
    quat_t relative = quat_multiply(quat_conjugate(q), attitude);
    if (relative.w < 0.0f) {
        relative = (quat_t){-relative.w, -relative.x, -relative.y, -relative.z};
    }
    const float v[3] = {relative.x, relative.y, relative.z};
    /* Rows 1-3 of L(Q*): vec(Q* Q') = m Q', zero at Q' = Q. */
    const float m[3][4] = {
        {-q.x, q.w, q.z, -q.y},
        {-q.y, -q.z, q.w, q.x},
        {-q.z, q.y, -q.x, q.w},
    };
    for (int i = 0; i < 3; i++) {
        /* Row i of C^T: column i of C. */
        float h[4] = {0.0f, 0.0f, 0.0f, 0.0f};
        float z = 0.0f;
        for (int k = i; k < 3; k++) {
            z += c[k][i] * v[k];
            for (int j = 0; j < 4; j++) {
                h[j] += c[k][i] * m[k][j];
            }
        }
        float predicted = 0.0f;
        for (int j = 0; j < 4; j++) {
            predicted += h[j] * ekf->x[EKF_QUAT + j];
        }
        quaternion_row_update(ekf, h, z - predicted);
    }
    mirror_upper(ekf->p);
    set_attitude(ekf, quat_normalise(ekf_attitude(ekf)));
    return true;
}

quat_t ekf_attitude(const ekf_t *ekf)
{
    const float *q = &ekf->x[EKF_QUAT];
    return (quat_t){q[0], q[1], q[2], q[3]};
}

vec3_t ekf_rate(const ekf_t *ekf)
{
    return (vec3_t){ekf->x[EKF_RATE], ekf->x[EKF_RATE + 1], ekf->x[EKF_RATE + 2]};
}

vec3_t ekf_bias(const ekf_t *ekf)
{
    return (vec3_t){ekf->x[EKF_BIAS], ekf->x[EKF_BIAS + 1], ekf->x[EKF_BIAS + 2]};
}
