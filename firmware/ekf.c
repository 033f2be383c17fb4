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

#define MAX_ROWS 4

/* Lower-triangular l with l l^T = a for the leading m x m block of a symmetric a; false
 * unless positive definite (NaN included). */
static bool cholesky(int m, float a[MAX_ROWS][MAX_ROWS], float l[MAX_ROWS][MAX_ROWS])
{
    for (int i = 0; i < m; i++) {
        for (int j = 0; j <= i; j++) {
            float sum = a[i][j];
            for (int k = 0; k < j; k++) {
                sum -= l[i][k] * l[j][k];
            }
            if (i == j) {
                if (!(sum > 0.0f)) {
                    return false;
                }
                l[i][i] = sqrtf(sum);
            } else {
                l[i][j] = sum / l[j][j];
            }
        }
    }
    return true;
}

/* Linear update of m rows given U = P H^T (N x m), S = H P H^T + R and the innovation:
 * x += U S^-1 innovation, P -= U S^-1 U^T. With S = L L^T and V = L^-1 U^T the covariance
 * step is P -= V^T V: symmetric by construction, and one pass over P for all the rows where
 * row-by-row updates would make m. P must be full on entry; it is full on return. */
static bool batch_update(ekf_t *ekf, float u[N][MAX_ROWS], float s[MAX_ROWS][MAX_ROWS],
                         const float innovation[MAX_ROWS], int m)
{
    float l[MAX_ROWS][MAX_ROWS];
    if (!cholesky(m, s, l)) {
        return false;
    }
    /* V^T, padded with zero rows to MAX_ROWS so that the loops below have fixed lengths
     * (unrolled, no per-element loop control). */
    float vt[N][MAX_ROWS] = {{0.0f}};
    float w[MAX_ROWS] = {0.0f};
    for (int i = 0; i < m; i++) {
        float inv = 1.0f / l[i][i];
        float wi = innovation[i];
        for (int k = 0; k < i; k++) {
            wi -= l[i][k] * w[k];
        }
        w[i] = wi * inv;
        for (int c = 0; c < N; c++) {
            float sum = u[c][i];
            for (int k = 0; k < i; k++) {
                sum -= l[i][k] * vt[c][k];
            }
            vt[c][i] = sum * inv;
        }
    }
    float (*p)[N] = ekf->p;
    for (int r = 0; r < N; r++) {
        const float *vr = vt[r];
        ekf->x[r] += vr[0] * w[0] + vr[1] * w[1] + vr[2] * w[2] + vr[3] * w[3];
    }
    /* Three rows is the common case (gyro, fitted attitude): a quarter less work than four. */
    if (m <= 3) {
        for (int r = 0; r < N; r++) {
            const float *vr = vt[r];
            for (int c = r; c < N; c++) {
                p[r][c] -= vr[0] * vt[c][0] + vr[1] * vt[c][1] + vr[2] * vt[c][2];
            }
        }
    } else {
        for (int r = 0; r < N; r++) {
            const float *vr = vt[r];
            for (int c = r; c < N; c++) {
                p[r][c] -= vr[0] * vt[c][0] + vr[1] * vt[c][1] + vr[2] * vt[c][2] +
                           vr[3] * vt[c][3];
            }
        }
    }
    mirror_upper(p);
    return true;
}

void ekf_update_gyro(ekf_t *ekf, vec3_t gyro_radps, float variance, const bool use_axis[3])
{
    const float z[3] = {gyro_radps.x, gyro_radps.y, gyro_radps.z};
    float (*p)[N] = ekf->p;
    float u[N][MAX_ROWS], s[MAX_ROWS][MAX_ROWS], innovation[MAX_ROWS];
    int axes[3], m = 0;
    for (int i = 0; i < 3; i++) {
        if (use_axis[i]) {
            axes[m++] = i;
        }
    }
    /* h = e_rate + e_bias per axis. */
    for (int r = 0; r < m; r++) {
        int rate = EKF_RATE + axes[r], bias = EKF_BIAS + axes[r];
        innovation[r] = z[axes[r]] - ekf->x[rate] - ekf->x[bias];
        for (int k = 0; k < N; k++) {
            u[k][r] = p[k][rate] + p[k][bias];
        }
    }
    for (int r = 0; r < m; r++) {
        for (int c = 0; c < m; c++) {
            s[r][c] = u[EKF_RATE + axes[r]][c] + u[EKF_BIAS + axes[r]][c] +
                      (r == c ? variance : 0.0f);
        }
    }
    (void)batch_update(ekf, u, s, innovation, m); /* S >= variance I > 0 */
}

/* Rows h (m x 4) acting on the quaternion, with noise R: U = P[:, Q] h^T, S = h PQQ h^T + R. */
static bool quaternion_update(ekf_t *ekf, const float h[MAX_ROWS][4], const float z[MAX_ROWS],
                              float r[MAX_ROWS][MAX_ROWS], int m)
{
    float (*p)[N] = ekf->p;
    float u[N][MAX_ROWS], s[MAX_ROWS][MAX_ROWS], innovation[MAX_ROWS];
    for (int i = 0; i < m; i++) {
        float predicted = 0.0f;
        for (int j = 0; j < 4; j++) {
            predicted += h[i][j] * ekf->x[EKF_QUAT + j];
        }
        innovation[i] = z[i] - predicted;
        for (int k = 0; k < N; k++) {
            float sum = 0.0f;
            for (int j = 0; j < 4; j++) {
                sum += p[k][EKF_QUAT + j] * h[i][j];
            }
            u[k][i] = sum;
        }
    }
    for (int i = 0; i < m; i++) {
        for (int c = 0; c < m; c++) {
            float sum = r[i][c];
            for (int j = 0; j < 4; j++) {
                sum += h[i][j] * u[EKF_QUAT + j][c];
            }
            s[i][c] = sum;
        }
    }
    if (!batch_update(ekf, u, s, innovation, m)) {
        return false;
    }
    set_attitude(ekf, quat_normalise(ekf_attitude(ekf)));
    return true;
}

void ekf_update_attitude(ekf_t *ekf, quat_t attitude, float variance)
{
    if (quat_dot(attitude, ekf_attitude(ekf)) < 0.0f) {
        attitude = (quat_t){-attitude.w, -attitude.x, -attitude.y, -attitude.z};
    }
    const float h[MAX_ROWS][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}};
    const float z[MAX_ROWS] = {attitude.w, attitude.x, attitude.y, attitude.z};
    float r[MAX_ROWS][MAX_ROWS] = {{variance}, {0, variance}, {0, 0, variance}, {0, 0, 0, variance}};
    (void)quaternion_update(ekf, h, z, r, 4); /* S >= variance I > 0 */
}

bool ekf_update_attitude_information(ekf_t *ekf, quat_t attitude, float information[3][3])
{
    float a[MAX_ROWS][MAX_ROWS], c[MAX_ROWS][MAX_ROWS];
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            a[i][j] = information[i][j];
        }
    }
    if (!cholesky(3, a, c)) {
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
    /* Whitened by C^T (row i of C^T is column i of C): unit noise. */
    float h[MAX_ROWS][4] = {{0.0f}};
    float z[MAX_ROWS] = {0.0f};
    float identity[MAX_ROWS][MAX_ROWS] = {{1.0f}, {0.0f, 1.0f}, {0.0f, 0.0f, 1.0f}};
    for (int i = 0; i < 3; i++) {
        for (int k = i; k < 3; k++) {
            z[i] += c[k][i] * v[k];
            for (int j = 0; j < 4; j++) {
                h[i][j] += c[k][i] * m[k][j];
            }
        }
    }
    return quaternion_update(ekf, (const float(*)[4])h, z, identity, 3);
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
