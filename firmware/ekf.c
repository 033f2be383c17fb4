#include "armpose/ekf.h"

#include <math.h>

#define N EKF_STATE_SIZE
#define W EKF_ROW_STRIDE

/* On a vector target P stays exactly symmetric only if each element and its mirror image get
 * the same sum of the same products rounded the same way (see mirror_upper), so no
 * multiply-add may be fused: lanes and scalar code could fuse differently. GCC fuses none in
 * an ISO C mode (-std=c99, as every build here uses) unless told to (-ffp-contract=fast);
 * clang follows the pragma. */
#if EKF_VECTOR_WIDTH > 1
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__) && !defined(__STRICT_ANSI__)
#error \
    "ekf.c with EKF_VECTOR_WIDTH > 1 needs an ISO C mode (-std=c99): GNU modes fuse multiply-adds"
#endif
#endif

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
        for (int j = 0; j < W; j++) {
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
    float(*p)[W] = ekf->p;
    /* P' = A P A with A = diag(a, a, a, 1, ...): the rate columns, then the rate rows, whole
     * rows at a time (a rate-rate element is scaled twice, as it must be). */
    for (int r = 0; r < N; r++) {
        for (int c = 0; c < 3; c++) {
            p[r][EKF_RATE + c] *= a;
        }
    }
    for (int i = 0; i < 3; i++) {
        ekf->x[EKF_RATE + i] *= a;
        for (int c = 0; c < W; c++) {
            p[EKF_RATE + i][c] *= a;
        }
        p[EKF_RATE + i][EKF_RATE + i] += ekf->rate_var;
        p[EKF_BIAS + i][EKF_BIAS + i] += ekf->bias_var;
    }
}

/* F = [[I, 0, 0], [0, I, 0], [B, 0, M]] with B = dt/2 L(Q)[:, 1:] and M = Rm(dq)
 * (docs/method.md). P' = F P F^T + Qd changes only the quaternion rows and columns:
 * with Y = F P restricted to those rows (Y_r = B_r P_rate + M_r P_quat, row by row),
 * P'[Q, not Q] = Y[:, not Q] and P'QQ = Y[:, rate] B^T + Y[:, Q] M^T. A dense product would
 * cost four times as much: F is mostly identity or zero. The passes run along rows of P
 * (equal to its columns, P being exactly symmetric) so that they vectorise. */
void ekf_propagate_attitude(ekf_t *ekf, float dt_s)
{
    float *x = ekf->x;
    float(*p)[W] = ekf->p;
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

    float y[4][W];
    for (int r = 0; r < 4; r++) {
        for (int c = 0; c < W; c++) {
            y[r][c] = b[r][0] * p[EKF_RATE][c] + b[r][1] * p[EKF_RATE + 1][c] +
                      b[r][2] * p[EKF_RATE + 2][c] + m[r][0] * p[EKF_QUAT][c] +
                      m[r][1] * p[EKF_QUAT + 1][c] + m[r][2] * p[EKF_QUAT + 2][c] +
                      m[r][3] * p[EKF_QUAT + 3][c];
        }
    }
    float qq[4][4];
    for (int r = 0; r < 4; r++) {
        for (int c = r; c < 4; c++) {
            qq[r][c] = b[r][0] * y[c][EKF_RATE] + b[r][1] * y[c][EKF_RATE + 1] +
                       b[r][2] * y[c][EKF_RATE + 2] + m[r][0] * y[c][EKF_QUAT] +
                       m[r][1] * y[c][EKF_QUAT + 1] + m[r][2] * y[c][EKF_QUAT + 2] +
                       m[r][3] * y[c][EKF_QUAT + 3];
        }
        qq[r][r] += ekf->quat_var;
    }
    for (int r = 0; r < 4; r++) {
        for (int c = 0; c < EKF_QUAT; c++) {
            p[EKF_QUAT + r][c] = y[r][c];
            p[c][EKF_QUAT + r] = y[r][c];
        }
        for (int c = 0; c < 4; c++) {
            p[EKF_QUAT + r][EKF_QUAT + c] = r <= c ? qq[r][c] : qq[c][r];
        }
    }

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

/* A scalar target (EKF_VECTOR_WIDTH 1) updates the upper triangle of P and copies it to the
 * lower: a copy costs less than the multiply-adds, far less in soft float. A vector target
 * updates whole rows: there the 45 strided copies would cost more than the lanes they save
 * (600 x86 instructions a step). Each element then gets the same sum of the same products as
 * its mirror image, so P stays exactly symmetric either way (no fused multiply-adds: see the
 * top of the file). */
#define UPPER_ONLY (EKF_VECTOR_WIDTH == 1)

static int first_updated_column(int row)
{
    return UPPER_ONLY ? row : 0;
}

static void mirror_upper(float p[N][W])
{
    for (int r = 1; r < N; r++) {
        for (int c = 0; c < first_updated_column(r); c++) {
            p[r][c] = p[c][r];
        }
    }
}

/* Linear update of m rows given U^T = H P (m x N), S = H P H^T + R and the innovation:
 * x += U S^-1 innovation, P -= U S^-1 U^T. With S = L L^T and V = L^-1 U^T the covariance
 * step is P -= V^T V: one pass over P for all the rows where row-by-row updates would make
 * m. P must be symmetric on entry. */
static bool batch_update(ekf_t *ekf, const float ut[MAX_ROWS][W], float s[MAX_ROWS][MAX_ROWS],
                         const float innovation[MAX_ROWS], int m)
{
    float l[MAX_ROWS][MAX_ROWS];
    if (!cholesky(m, s, l)) {
        return false;
    }
    float v[MAX_ROWS][W];
    float w[MAX_ROWS];
    for (int i = 0; i < m; i++) {
        float inv = 1.0f / l[i][i];
        float wi = innovation[i];
        for (int k = 0; k < i; k++) {
            wi -= l[i][k] * w[k];
        }
        w[i] = wi * inv;
        for (int c = 0; c < W; c++) {
            v[i][c] = ut[i][c];
        }
        for (int k = 0; k < i; k++) {
            for (int c = 0; c < W; c++) {
                v[i][c] -= l[i][k] * v[k][c];
            }
        }
        for (int c = 0; c < W; c++) {
            v[i][c] *= inv;
        }
    }
    /* Rows of V past m are zero so that the sums below have fixed lengths. */
    for (int i = m; i < MAX_ROWS; i++) {
        w[i] = 0.0f;
        for (int c = 0; c < W; c++) {
            v[i][c] = 0.0f;
        }
    }
    float(*p)[W] = ekf->p;
    /* Three rows is the common case (gyro, fitted attitude): a quarter less work than four. */
    if (m <= 3) {
        for (int c = 0; c < N; c++) {
            ekf->x[c] += v[0][c] * w[0] + v[1][c] * w[1] + v[2][c] * w[2];
        }
        for (int r = 0; r < N; r++) {
            float v0 = v[0][r], v1 = v[1][r], v2 = v[2][r];
            for (int c = first_updated_column(r); c < W; c++) {
                p[r][c] -= v0 * v[0][c] + v1 * v[1][c] + v2 * v[2][c];
            }
        }
    } else {
        for (int c = 0; c < N; c++) {
            ekf->x[c] += v[0][c] * w[0] + v[1][c] * w[1] + v[2][c] * w[2] + v[3][c] * w[3];
        }
        for (int r = 0; r < N; r++) {
            float v0 = v[0][r], v1 = v[1][r], v2 = v[2][r], v3 = v[3][r];
            for (int c = first_updated_column(r); c < W; c++) {
                p[r][c] -= v0 * v[0][c] + v1 * v[1][c] + v2 * v[2][c] + v3 * v[3][c];
            }
        }
    }
    mirror_upper(p);
    return true;
}

void ekf_update_gyro(ekf_t *ekf, vec3_t gyro_radps, float variance, const bool use_axis[3])
{
    const float z[3] = {gyro_radps.x, gyro_radps.y, gyro_radps.z};
    float(*p)[W] = ekf->p;
    float ut[MAX_ROWS][W], s[MAX_ROWS][MAX_ROWS], innovation[MAX_ROWS];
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
        for (int k = 0; k < W; k++) {
            ut[r][k] = p[rate][k] + p[bias][k];
        }
    }
    for (int r = 0; r < m; r++) {
        for (int c = 0; c < m; c++) {
            s[r][c] =
                ut[c][EKF_RATE + axes[r]] + ut[c][EKF_BIAS + axes[r]] + (r == c ? variance : 0.0f);
        }
    }
    (void)batch_update(ekf, (const float(*)[W])ut, s, innovation, m); /* S >= variance I > 0 */
}

/* Rows h (m x 4) acting on the quaternion, with noise R: U^T = h P[Q, :], S = U^T[:, Q] h^T + R. */
static bool quaternion_update(ekf_t *ekf, const float h[MAX_ROWS][4], const float z[MAX_ROWS],
                              float r[MAX_ROWS][MAX_ROWS], int m)
{
    float(*p)[W] = ekf->p;
    float ut[MAX_ROWS][W], s[MAX_ROWS][MAX_ROWS], innovation[MAX_ROWS];
    for (int i = 0; i < m; i++) {
        float predicted = 0.0f;
        for (int j = 0; j < 4; j++) {
            predicted += h[i][j] * ekf->x[EKF_QUAT + j];
        }
        innovation[i] = z[i] - predicted;
        for (int k = 0; k < W; k++) {
            ut[i][k] = h[i][0] * p[EKF_QUAT][k] + h[i][1] * p[EKF_QUAT + 1][k] +
                       h[i][2] * p[EKF_QUAT + 2][k] + h[i][3] * p[EKF_QUAT + 3][k];
        }
    }
    for (int i = 0; i < m; i++) {
        for (int c = 0; c < m; c++) {
            float sum = r[i][c];
            for (int j = 0; j < 4; j++) {
                sum += h[i][j] * ut[c][EKF_QUAT + j];
            }
            s[i][c] = sum;
        }
    }
    if (!batch_update(ekf, (const float(*)[W])ut, s, innovation, m)) {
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
    float r[MAX_ROWS][MAX_ROWS] = {
        {variance}, {0, variance}, {0, 0, variance}, {0, 0, 0, variance}};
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

void ekf_normalise_attitude(ekf_t *ekf)
{
    set_attitude(ekf, quat_normalise(ekf_attitude(ekf)));
}

bool ekf_state_usable(const ekf_t *ekf)
{
    for (int i = 0; i < EKF_STATE_SIZE; i++) {
        if (!isfinite(ekf->x[i])) {
            return false;
        }
    }
    float norm = quat_norm(ekf_attitude(ekf));
    return norm >= 0.5f && norm <= 1.5f;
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
