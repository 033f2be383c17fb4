/* Calibration from ordinary movement: collection into windows, and the staged
 * Levenberg-Marquardt fit over them (docs/calibration.md has the model and its reasons). */
#include "armpose/calibration.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "armpose/arm_kinematics.h"

/* The fitted parameters, in this order. The mounting is a small rotation (arm axes) applied
 * to the nominal one, and point B lies the board's own axial separation below A. */
enum {
    P_SHOULDER_X,
    P_SHOULDER_Y,
    P_SHOULDER_Z,
    P_UPPER_ARM,
    P_FOREARM,
    P_MOUNT_X,
    P_MOUNT_Y,
    P_MOUNT_Z,
    P_A_X,
    P_A_Y,
    P_A_Z,
    P_B_X,
    P_B_Y,
    P_TIME_OFFSET,
    PARAMS
};
/* The first stage fits the geometry that moves the posture most, with the points and the
 * time offset at their start values: the points are seen only through the lever arm, and
 * freeing them before the rest is close lets them absorb its error. */
#define GEOMETRY_PARAMS 8

/* Residuals per window: the angle consistency, the points' difference (3), |g|. */
#define RESIDUALS 5
#define GROUPS 3

/* Windows on either side smoothed into each gravity direction by the gyro's relative
 * rotation: the accelerometers' noise averages down while the gyro's random walk over
 * +-0.25 s stays below it. */
#define SMOOTH_HALF 5
/* Neighbouring residuals share smoothed data, so (J^T W J)^-1 counts each window's noise
 * about 2 * SMOOTH_HALF + 1 times; the uncertainty is scaled back by the square root. */
#define CORRELATION_SCALE 3.3f

/* In brisk reaches the model's own errors grow with the angular acceleration: the 50 ms
 * means, and alpha as a difference of them, lag what they summarise. On a fast session at
 * the true parameters the angle residual is 0.4 mrad at rest and 1.1 mrad beyond
 * 10 rad/s^2, against 0.15-0.2 mrad in slow reaching. A window's residuals are weighted by
 * 1 / sqrt(1 + (DYNAMIC_ANGLE_ERROR_S2 |alpha| / STILL_ANGLE_NOISE_RAD)^2): on that fast
 * session, forearm and mounting errors fell from 0.72 mm and 0.15 deg to 0.18 mm and
 * 0.02 deg, and slow sessions lost nothing. */
#define DYNAMIC_ANGLE_ERROR_S2 3e-5f
#define STILL_ANGLE_NOISE_RAD 2e-4f
/* The smoothed specific force's noise (ADXL203, 110 ug/rtHz: 2.4e-3 m/s^2 in a 50 ms mean,
 * over 11 windows), and the smoothed angular acceleration's error: the lag of differences
 * of 50 ms means in brisk reaches, a fraction of alpha that smoothing does not average
 * (from the fast sessions' residual). The gyro's own noise in those differences
 * telescopes away in the sum over 11 windows: at rest the weights are equal. */
#define ACCEL_WINDOW_NOISE_MPS2 7e-4f
#define ALPHA_RELATIVE_ERROR 0.006f

/* Gyro bias: the fitted attitudes SPAN windows (2 s) apart against the gyro between them. */
#define BIAS_SPAN 40u
#define BIAS_ROUNDS 3
#define MAX_ITERATIONS 40u
#define CONVERGED_DECREASE 1e-5f

/* What "good" means: no parameter's one sigma above what its error may cost (about 0.15 deg
 * of posture, docs/calibration.md), and an angle residual near the noise. */
#define WEAK_SHOULDER_M 0.5e-3f
#define WEAK_SEGMENT_M 0.5e-3f
#define WEAK_MOUNT_RAD 1.75e-3f
#define WEAK_POINT_AXIAL_M 3e-3f
#define WEAK_POINT_RADIAL_M 2e-3f
#define WEAK_BIAS_RADPS 0.5e-3f
#define MAX_RESIDUAL_RAD 1.0e-3f

typedef struct {
    const calibration_t *calibration;
    quat_t mount_start;
    float separation_z_m; /* z_B - z_A, the board's geometry */
    vec3_t bias;
    float sigma[GROUPS];
    bool free[PARAMS];
    calibration_tick_t tick;
    void *tick_context;
} fit_t;

/* Per window, from the data and the bias only (not the geometry). */
typedef struct {
    vec3_t accel_a_sum; /* smoothed means of f_A and f_B, board axes at k */
    vec3_t accel_b_sum;
    float lever_sum[3][3]; /* smoothed mean of alpha x + omega x omega x */
    float lever_own[3][3]; /* this window's own */
    float dynamic_scale;   /* how much the residuals' spread grows with alpha */
    float alpha_variance;  /* of this window's angular acceleration, (rad/s^2)^2 */
    vec3_t wrist_velocity;
} window_terms_t;

static const float step_size[PARAMS] = {1e-4f, 1e-4f, 1e-4f, 1e-4f, 1e-4f, 1e-4f, 1e-4f,
                                        1e-4f, 1e-4f, 1e-4f, 1e-4f, 1e-4f, 1e-4f, 1e-5f};

static bool vec3_finite(vec3_t v)
{
    return isfinite(v.x) && isfinite(v.y) && isfinite(v.z);
}

static vec3_t mat_apply(float m[3][3], vec3_t v)
{
    vec3_t r = {m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
                m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
                m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z};
    return r;
}

static vec3_t mat_apply_transpose(float m[3][3], vec3_t v)
{
    vec3_t r = {m[0][0] * v.x + m[1][0] * v.y + m[2][0] * v.z,
                m[0][1] * v.x + m[1][1] * v.y + m[2][1] * v.z,
                m[0][2] * v.x + m[1][2] * v.y + m[2][2] * v.z};
    return r;
}

/* [alpha]x + [omega]x [omega]x: the dynamic part at p is this times p. */
static void lever_matrix(vec3_t w, vec3_t a, float m[3][3])
{
    m[0][0] = -(w.y * w.y + w.z * w.z);
    m[1][1] = -(w.x * w.x + w.z * w.z);
    m[2][2] = -(w.x * w.x + w.y * w.y);
    m[0][1] = w.x * w.y - a.z;
    m[1][0] = w.x * w.y + a.z;
    m[0][2] = w.x * w.z + a.y;
    m[2][0] = w.x * w.z - a.y;
    m[1][2] = w.y * w.z - a.x;
    m[2][1] = w.y * w.z + a.x;
}

/* ---------------------------------------------------------------- collection */

static void start_window(calibration_t *c, bool follows)
{
    c->sum_wrist = c->sum_accel_a = c->sum_accel_b = (vec3_t){0.0f, 0.0f, 0.0f};
    c->rotation = (quat_t){1.0f, 0.0f, 0.0f, 0.0f};
    c->duration_s = 0.0f;
    c->count = 0u;
    c->window_follows = follows;
}

/* A gap or an unusable sample: the window in progress is dropped, the filters restart and
 * the next window does not continue the last stored one. */
static void break_collection(calibration_t *c)
{
    sensor_filter_inverse_reset(&c->accel_a_filter);
    sensor_filter_inverse_reset(&c->accel_b_filter);
    sensor_filter_inverse_reset(&c->gyro_filter);
    c->started = false;
    start_window(c, false);
}

estimator_error_t calibration_initialise(calibration_t *calibration,
                                         const estimator_config_t *nominal)
{
    estimator_error_t error;
    if (calibration == NULL || nominal == NULL) {
        return ESTIMATOR_ERROR_NULL;
    }
    error = estimator_config_check(nominal, NULL);
    if (error != ESTIMATOR_OK) {
        return error;
    }
    memset(calibration, 0, offsetof(calibration_t, windows));
    calibration->nominal = *nominal;
    calibration->nominal.mount = quat_normalise(nominal->mount);
    sensor_filter_inverse_init(&calibration->accel_a_filter, nominal->accel_filter_hz);
    sensor_filter_inverse_init(&calibration->accel_b_filter, nominal->accel_filter_hz);
    sensor_filter_inverse_init(&calibration->gyro_filter, nominal->gyro_filter_hz);
    break_collection(calibration);
    return ESTIMATOR_OK;
}

static bool sample_usable(const estimator_config_t *n, const estimator_sample_t *s)
{
    const uint32_t unusable = ESTIMATOR_FLAG_ACCEL_SATURATED | ESTIMATOR_FLAG_GYRO_SATURATED |
                              ESTIMATOR_INPUT_GYRO_X_UNUSABLE | ESTIMATOR_INPUT_GYRO_Y_UNUSABLE |
                              ESTIMATOR_INPUT_GYRO_Z_UNUSABLE | ESTIMATOR_INPUT_POSE_STALE;
    const float accel_limit = n->accel_range_mps2 * n->saturation_fraction;
    const float gyro_limit = n->gyro_range_radps * n->saturation_fraction;
    const vec3_t *accel[2] = {&s->accel_a_mps2, &s->accel_b_mps2};
    size_t i;
    if ((s->sensor_flags & unusable) != 0u || !vec3_finite(s->gyro_radps) ||
        !vec3_finite(s->accel_a_mps2) || !vec3_finite(s->accel_b_mps2) ||
        !vec3_finite(s->wrist_m) ||
        vec3_norm(vec3_sub(s->wrist_m, n->shoulder_m)) >
            n->upper_arm_m + n->forearm_m + n->wrist_reach_margin_m + ESTIMATOR_MAX_SHOULDER_M) {
        return false;
    }
    for (i = 0; i < 2; i++) {
        if (fabsf(accel[i]->x) > accel_limit || fabsf(accel[i]->y) > accel_limit ||
            fabsf(accel[i]->z) > accel_limit) {
            return false;
        }
    }
    return fabsf(s->gyro_radps.x) <= gyro_limit && fabsf(s->gyro_radps.y) <= gyro_limit &&
           fabsf(s->gyro_radps.z) <= gyro_limit;
}

static void close_window(calibration_t *c)
{
    calibration_window_t *w;
    float n = (float)c->count;
    if (c->window_count >= CALIBRATION_CAPACITY) {
        c->samples_dropped += c->count;
        start_window(c, false);
        return;
    }
    w = &c->windows[c->window_count++];
    w->wrist_m = vec3_scale(c->sum_wrist, 1.0f / n);
    w->accel_a_mps2 = vec3_scale(c->sum_accel_a, 1.0f / n);
    w->accel_b_mps2 = vec3_scale(c->sum_accel_b, 1.0f / n);
    {
        /* The rotation vector of the integrated quaternion (shortest way round). */
        quat_t q = c->rotation.w < 0.0f
                       ? (quat_t){-c->rotation.w, -c->rotation.x, -c->rotation.y, -c->rotation.z}
                       : c->rotation;
        float s = sqrtf(q.x * q.x + q.y * q.y + q.z * q.z);
        float k = s > 1e-12f ? 2.0f * atan2f(s, q.w) / s : 2.0f;
        w->rotation_rad = (vec3_t){k * q.x, k * q.y, k * q.z};
    }
    w->duration_s = c->duration_s;
    c->collected_s += w->duration_s;
    w->follows_previous = c->window_follows;
    c->samples_used += c->count;
    start_window(c, true);
}

bool calibration_add(calibration_t *calibration, const estimator_sample_t *sample)
{
    calibration_t *c = calibration;
    const estimator_config_t *n;
    vec3_t accel_a, accel_b, rate;
    float dt;
    if (c == NULL || sample == NULL) {
        return false;
    }
    n = &c->nominal;
    dt = sample->dt_s;
    if (!sample_usable(n, sample) ||
        (c->started && !(isfinite(dt) && dt >= ESTIMATOR_MIN_DT_S && dt <= n->max_gap_s))) {
        break_collection(c);
        return false;
    }
    if (c->window_count >= CALIBRATION_CAPACITY) {
        c->samples_dropped++;
        return false;
    }
    if (!c->started) {
        /* The first sample of a run primes the filters; its interval is unknown. */
        (void)sensor_filter_inverse_apply(&c->accel_a_filter, sample->accel_a_mps2, 0.0f);
        (void)sensor_filter_inverse_apply(&c->accel_b_filter, sample->accel_b_mps2, 0.0f);
        (void)sensor_filter_inverse_apply(&c->gyro_filter, sample->gyro_radps, 0.0f);
        c->started = true;
        return true;
    }
    accel_a = sensor_filter_inverse_apply(&c->accel_a_filter, sample->accel_a_mps2, dt);
    accel_b = sensor_filter_inverse_apply(&c->accel_b_filter, sample->accel_b_mps2, dt);
    rate = sensor_filter_inverse_apply(&c->gyro_filter, sample->gyro_radps, dt);
    c->sum_wrist = vec3_add(c->sum_wrist, sample->wrist_m);
    c->sum_accel_a = vec3_add(c->sum_accel_a, accel_a);
    c->sum_accel_b = vec3_add(c->sum_accel_b, accel_b);
    c->rotation =
        quat_normalise(quat_multiply(c->rotation, quat_from_rotation_vector(vec3_scale(rate, dt))));
    c->duration_s += dt;
    c->count++;
    if (c->duration_s >= CALIBRATION_WINDOW_S - 0.5f * dt) {
        close_window(c);
    }
    return true;
}

float calibration_collected_s(const calibration_t *calibration)
{
    return calibration != NULL ? calibration->collected_s : 0.0f;
}

/* ---------------------------------------------------------------- the model */

static vec3_t window_rate(const calibration_window_t *w, vec3_t bias)
{
    return vec3_sub(vec3_scale(w->rotation_rad, 1.0f / w->duration_s), bias);
}

/* Half of a window's bias-corrected rotation: window centres are half a window from its
 * edges. */
static quat_t half_rotation(const calibration_window_t *w, vec3_t bias)
{
    return quat_from_rotation_vector(
        vec3_scale(vec3_sub(w->rotation_rad, vec3_scale(bias, w->duration_s)), 0.5f));
}

/* Whether window k has both neighbours without a gap (the derivatives need them). */
static bool window_centred(const calibration_t *c, uint32_t k)
{
    return k > 0u && k + 1u < c->window_count && c->windows[k].follows_previous &&
           c->windows[k + 1u].follows_previous;
}

/* sum += r m: the lever term of window j acts on the board-frame lever (the same in every
 * window: the board is rigid), and its result is carried into window k's axes by r. */
static void add_rotated(float sum[3][3], float r[3][3], float m[3][3])
{
    size_t i, j, l;
    for (i = 0; i < 3; i++) {
        for (j = 0; j < 3; j++) {
            float v = 0.0f;
            for (l = 0; l < 3; l++) {
                v += r[i][l] * m[l][j];
            }
            sum[i][j] += v;
        }
    }
}

/* Window k's lever matrix; returns its residuals' spread relative to a still arm's, and
 * (alpha_variance, may be NULL) how uncertain its angular acceleration is. */
static float own_lever(const calibration_t *c, uint32_t k, vec3_t bias, float m[3][3],
                       float *alpha_variance)
{
    const calibration_window_t *w = c->windows;
    vec3_t rate = window_rate(&w[k], bias);
    vec3_t accel = vec3_scale(
        vec3_sub(window_rate(&w[k + 1u], bias), window_rate(&w[k - 1u], bias)),
        1.0f / (w[k - 1u].duration_s * 0.5f + w[k].duration_s + w[k + 1u].duration_s * 0.5f));
    float growth = DYNAMIC_ANGLE_ERROR_S2 * vec3_norm(accel) / STILL_ANGLE_NOISE_RAD;
    if (alpha_variance != NULL) {
        float sigma = ALPHA_RELATIVE_ERROR * vec3_norm(accel);
        *alpha_variance = sigma * sigma;
    }
    lever_matrix(rate, accel, m);
    return sqrtf(1.0f + growth * growth);
}

/* The smoothed gravity and lever terms of window k: each neighbour j's specific force and
 * lever matrix carried into window k's board axes by the gyro's rotation from k to j. */
static void window_terms(const calibration_t *c, uint32_t k, vec3_t bias, window_terms_t *t)
{
    const calibration_window_t *w = c->windows;
    float count = 1.0f;
    int direction;
    size_t i, j;
    t->dynamic_scale = own_lever(c, k, bias, t->lever_own, &t->alpha_variance);
    t->accel_a_sum = w[k].accel_a_mps2;
    t->accel_b_sum = w[k].accel_b_mps2;
    memcpy(t->lever_sum, t->lever_own, sizeof t->lever_sum);
    for (direction = -1; direction <= 1; direction += 2) {
        quat_t q = {1.0f, 0.0f, 0.0f, 0.0f};
        uint32_t at = k;
        int step;
        for (step = 1; step <= SMOOTH_HALF; step++) {
            uint32_t next = direction > 0 ? at + 1u : at - 1u;
            float r[3][3];
            /* Neighbours whose own derivatives exist, without crossing a gap. */
            if ((direction > 0 && !window_centred(c, next)) ||
                (direction < 0 && (next == 0u || !window_centred(c, next)))) {
                break;
            }
            if (direction > 0) {
                q = quat_multiply(quat_multiply(q, half_rotation(&w[at], bias)),
                                  half_rotation(&w[next], bias));
            } else {
                q = quat_multiply(quat_multiply(q, quat_conjugate(half_rotation(&w[at], bias))),
                                  quat_conjugate(half_rotation(&w[next], bias)));
            }
            quat_to_matrix(q, r);
            {
                float m[3][3];
                (void)own_lever(c, next, bias, m, NULL);
                t->accel_a_sum = vec3_add(t->accel_a_sum, mat_apply(r, w[next].accel_a_mps2));
                t->accel_b_sum = vec3_add(t->accel_b_sum, mat_apply(r, w[next].accel_b_mps2));
                add_rotated(t->lever_sum, r, m);
            }
            count += 1.0f;
            at = next;
        }
    }
    t->accel_a_sum = vec3_scale(t->accel_a_sum, 1.0f / count);
    t->accel_b_sum = vec3_scale(t->accel_b_sum, 1.0f / count);
    for (i = 0; i < 3; i++) {
        for (j = 0; j < 3; j++) {
            t->lever_sum[i][j] /= count;
        }
    }
    t->wrist_velocity = vec3_scale(
        vec3_sub(w[k + 1u].wrist_m, w[k - 1u].wrist_m),
        1.0f / (w[k - 1u].duration_s * 0.5f + w[k].duration_s + w[k + 1u].duration_s * 0.5f));
}

typedef struct {
    vec3_t shoulder;
    float upper_arm, forearm;
    float mount[3][3]; /* R(mount): board to arm */
    vec3_t point_a, point_b;
    float time_offset;
} geometry_t;

static quat_t fitted_mount(const fit_t *fit, const float *x)
{
    vec3_t turn = {x[P_MOUNT_X], x[P_MOUNT_Y], x[P_MOUNT_Z]};
    return quat_normalise(quat_multiply(quat_from_rotation_vector(turn), fit->mount_start));
}

static void geometry_of(const fit_t *fit, const float *x, geometry_t *g)
{
    g->shoulder = (vec3_t){x[P_SHOULDER_X], x[P_SHOULDER_Y], x[P_SHOULDER_Z]};
    g->upper_arm = x[P_UPPER_ARM];
    g->forearm = x[P_FOREARM];
    quat_to_matrix(fitted_mount(fit, x), g->mount);
    g->point_a = (vec3_t){x[P_A_X], x[P_A_Y], x[P_A_Z]};
    g->point_b = (vec3_t){x[P_B_X], x[P_B_Y], x[P_A_Z] + fit->separation_z_m};
    g->time_offset = x[P_TIME_OFFSET];
}

/* The gravity direction (arm axes) of window k. Any weights w_A + w_B = 1 give gravity
 * once the dynamic part at their lever w_A p_A + w_B p_B is removed; they differ in the
 * errors they pass. Equal weights pass the least accelerometer noise (x 0.71) but leave
 * the lever of the points' mean distance, decimetres, and with it the angular
 * acceleration's error; the estimator's eq 5 weights cancel the axial lever (centimetres
 * left) but pass the noise two to three times over. Per window the weight minimises the
 * sum: sigma_f^2 (w_A^2 + w_B^2) + sigma_alpha^2 (z_B + w_A (z_A - z_B))^2. Measured on
 * twelve patients: eq 5's weights throughout cost a long-armed patient (points 21-33 cm
 * down) 0.54 mm of forearm; equal weights throughout cost fast sessions 0.37 mm. */
static float point_a_weight(const geometry_t *g, const window_terms_t *t)
{
    const float noise = ACCEL_WINDOW_NOISE_MPS2 * ACCEL_WINDOW_NOISE_MPS2;
    float span = g->point_a.z - g->point_b.z;
    return (noise - t->alpha_variance * span * g->point_b.z) /
           (2.0f * noise + t->alpha_variance * span * span);
}

static vec3_t arm_up(geometry_t *g, window_terms_t *t, float *magnitude)
{
    float weight_a = point_a_weight(g, t);
    float weight_b = 1.0f - weight_a;
    vec3_t lever = vec3_add(vec3_scale(g->point_a, weight_a), vec3_scale(g->point_b, weight_b));
    vec3_t combined =
        vec3_add(vec3_scale(t->accel_a_sum, weight_a), vec3_scale(t->accel_b_sum, weight_b));
    vec3_t up_board =
        vec3_sub(combined, mat_apply(t->lever_sum, mat_apply_transpose(g->mount, lever)));
    float norm = vec3_norm(up_board);
    *magnitude = norm;
    return mat_apply(g->mount, vec3_scale(up_board, norm > 0.0f ? 1.0f / norm : 0.0f));
}

static vec3_t relative_wrist(const geometry_t *g, const calibration_window_t *w,
                             const window_terms_t *t)
{
    return vec3_sub(vec3_sub(w->wrist_m, vec3_scale(t->wrist_velocity, g->time_offset)),
                    g->shoulder);
}

static vec3_t wrist_in_arm(const geometry_t *g, vec3_t wrist)
{
    bool clipped;
    float sine = arm_elbow_sine(wrist, g->upper_arm, g->forearm, &clipped);
    return arm_wrist_in_upper_arm(sine, g->upper_arm, g->forearm);
}

/* Unweighted residuals of window k. */
static void residuals(const fit_t *fit, geometry_t *g, uint32_t k, window_terms_t *t, float gravity,
                      float r[RESIDUALS])
{
    const calibration_window_t *w = &fit->calibration->windows[k];
    float magnitude;
    vec3_t up = arm_up(g, t, &magnitude);
    vec3_t wrist = relative_wrist(g, w, t);
    vec3_t arm = wrist_in_arm(g, wrist);
    float wrist_norm = vec3_norm(wrist), arm_norm = vec3_norm(arm);
    vec3_t difference = vec3_sub(w->accel_a_mps2, w->accel_b_mps2);
    vec3_t predicted =
        mat_apply(t->lever_own, mat_apply_transpose(g->mount, vec3_sub(g->point_a, g->point_b)));
    /* The angle between up and the wrist direction is the same in both frames. */
    r[0] = arm_norm > 1e-6f && wrist_norm > 1e-6f
               ? vec3_dot(up, arm) / arm_norm - wrist.z / wrist_norm
               : 0.0f;
    r[1] = difference.x - predicted.x;
    r[2] = difference.y - predicted.y;
    r[3] = difference.z - predicted.z;
    r[4] = magnitude - gravity;
}

static void weigh(const fit_t *fit, const window_terms_t *t, float r[RESIDUALS])
{
    r[0] /= fit->sigma[0] * t->dynamic_scale;
    r[1] /= fit->sigma[1] * t->dynamic_scale;
    r[2] /= fit->sigma[1] * t->dynamic_scale;
    r[3] /= fit->sigma[1] * t->dynamic_scale;
    r[4] /= fit->sigma[2] * t->dynamic_scale;
}

/* A sum that keeps its low digits over thousands of terms (Kahan). */
typedef struct {
    float sum, carry;
} precise_sum_t;

static void precise_add(precise_sum_t *s, float v)
{
    float y = v - s->carry;
    float t = s->sum + y;
    s->carry = (t - s->sum) - y;
    s->sum = t;
}

typedef struct {
    float normal[PARAMS][PARAMS]; /* J^T W J over the free parameters */
    float gradient[PARAMS];       /* J^T W r */
    float group_square[GROUPS];   /* unweighted sums, for the noise levels */
    uint32_t rows;
} normal_t;

/* One pass over the windows: the cost, and with `normal` the Gauss-Newton system. */
static float evaluate(const fit_t *fit, const float *x, normal_t *normal)
{
    const calibration_t *c = fit->calibration;
    geometry_t g, shifted;
    precise_sum_t cost = {0.0f, 0.0f};
    precise_sum_t group[GROUPS] = {{0.0f, 0.0f}, {0.0f, 0.0f}, {0.0f, 0.0f}};
    uint32_t k, rows = 0;
    size_t i, j, p;
    if (fit->tick != NULL) {
        fit->tick(fit->tick_context);
    }
    geometry_of(fit, x, &g);
    if (normal != NULL) {
        memset(normal, 0, sizeof *normal);
    }
    for (k = 1; k + 1u < c->window_count; k++) {
        window_terms_t t;
        float r[RESIDUALS];
        if (!window_centred(c, k)) {
            continue;
        }
        window_terms(c, k, fit->bias, &t);
        residuals(fit, &g, k, &t, c->nominal.gravity_mps2, r);
        {
            /* The groups' noise is measured where the dynamics are not (reweigh). */
            float inverse = 1.0f / (t.dynamic_scale * t.dynamic_scale);
            precise_add(&group[0], r[0] * r[0] * inverse);
            precise_add(&group[1], (r[1] * r[1] + r[2] * r[2] + r[3] * r[3]) * inverse);
            precise_add(&group[2], r[4] * r[4] * inverse);
        }
        weigh(fit, &t, r);
        for (i = 0; i < RESIDUALS; i++) {
            precise_add(&cost, r[i] * r[i]);
        }
        rows++;
        if (normal != NULL) {
            float jac[PARAMS][RESIDUALS];
            for (p = 0; p < PARAMS; p++) {
                float moved[PARAMS], rp[RESIDUALS];
                if (!fit->free[p]) {
                    continue;
                }
                memcpy(moved, x, sizeof moved);
                moved[p] += step_size[p];
                geometry_of(fit, moved, &shifted);
                residuals(fit, &shifted, k, &t, c->nominal.gravity_mps2, rp);
                weigh(fit, &t, rp);
                for (i = 0; i < RESIDUALS; i++) {
                    jac[p][i] = (rp[i] - r[i]) / step_size[p];
                }
            }
            for (p = 0; p < PARAMS; p++) {
                if (!fit->free[p]) {
                    continue;
                }
                for (i = 0; i < RESIDUALS; i++) {
                    normal->gradient[p] += jac[p][i] * r[i];
                }
                for (j = p; j < PARAMS; j++) {
                    float v = 0.0f;
                    if (!fit->free[j]) {
                        continue;
                    }
                    for (i = 0; i < RESIDUALS; i++) {
                        v += jac[p][i] * jac[j][i];
                    }
                    normal->normal[p][j] += v;
                }
            }
        }
    }
    if (normal != NULL) {
        for (p = 0; p < PARAMS; p++) {
            for (j = 0; j < p; j++) {
                normal->normal[p][j] = normal->normal[j][p];
            }
        }
        normal->rows = rows;
        for (i = 0; i < GROUPS; i++) {
            normal->group_square[i] = group[i].sum;
        }
    }
    return rows > 0u ? cost.sum : INFINITY;
}

/* Solves a x = b for the n leading rows of an SPD system by Cholesky (a is overwritten).
 * False when it is not positive definite. */
static bool cholesky_solve(float a[PARAMS][PARAMS], float *b, size_t n)
{
    size_t i, j, k;
    for (j = 0; j < n; j++) {
        float d = a[j][j];
        for (k = 0; k < j; k++) {
            d -= a[j][k] * a[j][k];
        }
        if (!(d > 0.0f)) {
            return false;
        }
        a[j][j] = sqrtf(d);
        for (i = j + 1u; i < n; i++) {
            float v = a[i][j];
            for (k = 0; k < j; k++) {
                v -= a[i][k] * a[j][k];
            }
            a[i][j] = v / a[j][j];
        }
    }
    for (i = 0; i < n; i++) {
        float v = b[i];
        for (k = 0; k < i; k++) {
            v -= a[i][k] * b[k];
        }
        b[i] = v / a[i][i];
    }
    for (i = n; i-- > 0;) {
        float v = b[i];
        for (k = i + 1u; k < n; k++) {
            v -= a[k][i] * b[k];
        }
        b[i] = v / a[i][i];
    }
    return true;
}

/* The free parameters packed to the front. */
static size_t free_index(const fit_t *fit, size_t index[PARAMS])
{
    size_t p, n = 0;
    for (p = 0; p < PARAMS; p++) {
        if (fit->free[p]) {
            index[n++] = p;
        }
    }
    return n;
}

/* Levenberg-Marquardt over the free parameters; returns whether it converged. */
static bool minimise(fit_t *fit, float *x, uint32_t *iterations, float *final_cost)
{
    static const float damping_start = 1e-3f;
    size_t index[PARAMS];
    size_t n = free_index(fit, index);
    float damping = damping_start;
    uint32_t iteration;
    normal_t normal;
    float cost = evaluate(fit, x, &normal);
    bool converged = false;
    for (iteration = 0; iteration < MAX_ITERATIONS && !converged && isfinite(cost); iteration++) {
        bool accepted = false;
        (*iterations)++;
        while (!accepted && damping < 1e8f) {
            float a[PARAMS][PARAMS], b[PARAMS], trial[PARAMS];
            size_t i, j;
            for (i = 0; i < n; i++) {
                for (j = 0; j < n; j++) {
                    a[i][j] = normal.normal[index[i]][index[j]];
                }
                a[i][i] *= 1.0f + damping;
                b[i] = -normal.gradient[index[i]];
            }
            memcpy(trial, x, sizeof trial);
            if (cholesky_solve(a, b, n)) {
                float trial_cost;
                for (i = 0; i < n; i++) {
                    trial[index[i]] += b[i];
                }
                trial_cost = evaluate(fit, trial, NULL);
                if (trial_cost < cost) {
                    converged = cost - trial_cost < CONVERGED_DECREASE * cost;
                    memcpy(x, trial, sizeof trial);
                    cost = evaluate(fit, x, &normal);
                    damping = fmaxf(damping * 0.1f, 1e-7f);
                    accepted = true;
                    continue;
                }
            }
            damping *= 10.0f;
        }
        if (!accepted) {
            /* No step lowers the cost: a minimum to the precision the sums allow. */
            converged = true;
        }
    }
    *final_cost = cost;
    return converged;
}

/* Each residual group weighted by its own noise, measured at x. */
static void reweigh(fit_t *fit, const float *x)
{
    static const float floor_sigma[GROUPS] = {2e-5f, 5e-4f, 2e-4f};
    normal_t normal;
    bool free[PARAMS];
    memcpy(free, fit->free, sizeof free);
    memset(fit->free, 0, sizeof fit->free);
    (void)evaluate(fit, x, &normal);
    memcpy(fit->free, free, sizeof free);
    if (normal.rows == 0u) {
        return;
    }
    fit->sigma[0] = fmaxf(sqrtf(normal.group_square[0] / (float)normal.rows), floor_sigma[0]);
    fit->sigma[1] =
        fmaxf(sqrtf(normal.group_square[1] / (3.0f * (float)normal.rows)), floor_sigma[1]);
    fit->sigma[2] = fmaxf(sqrtf(normal.group_square[2] / (float)normal.rows), floor_sigma[2]);
}

/* ---------------------------------------------------------------- gyro bias */

/* The board's attitude (board to robot) in window k, from the gravity and wrist directions
 * (TRIAD: both pairs' frames, gravity first). */
static bool board_attitude(const fit_t *fit, geometry_t *g, uint32_t k, float attitude[3][3])
{
    window_terms_t t;
    float magnitude, world[3][3], arm[3][3], upper[3][3];
    vec3_t up, wrist, e1, e2, e3, f1, f2, f3;
    size_t i, j, l;
    window_terms(fit->calibration, k, fit->bias, &t);
    up = arm_up(g, &t, &magnitude);
    wrist = relative_wrist(g, &fit->calibration->windows[k], &t);
    e1 = (vec3_t){0.0f, 0.0f, 1.0f};
    e2 = vec3_cross(e1, wrist);
    f1 = up;
    f2 = vec3_cross(f1, wrist_in_arm(g, wrist));
    /* The wrist straight below (or above) the shoulder leaves the attitude about it open. */
    if (!(vec3_norm(e2) > 1e-3f * vec3_norm(wrist)) || !(vec3_norm(f2) > 1e-3f)) {
        return false;
    }
    e2 = vec3_scale(e2, 1.0f / vec3_norm(e2));
    e3 = vec3_cross(e1, e2);
    f2 = vec3_scale(f2, 1.0f / vec3_norm(f2));
    f3 = vec3_cross(f1, f2);
    {
        vec3_t ev[3] = {e1, e2, e3}, fv[3] = {f1, f2, f3};
        for (i = 0; i < 3; i++) {
            for (j = 0; j < 3; j++) {
                world[i][j] = (&ev[j].x)[i];
                arm[i][j] = (&fv[j].x)[i];
            }
        }
    }
    for (i = 0; i < 3; i++) {
        for (j = 0; j < 3; j++) {
            upper[i][j] = 0.0f;
            for (l = 0; l < 3; l++) {
                upper[i][j] += world[i][l] * arm[j][l];
            }
        }
    }
    for (i = 0; i < 3; i++) {
        for (j = 0; j < 3; j++) {
            attitude[i][j] = 0.0f;
            for (l = 0; l < 3; l++) {
                attitude[i][j] += upper[i][l] * g->mount[l][j];
            }
        }
    }
    return true;
}

/* The gyro's rotation from window k's centre to window k + span's, with a bias. */
static quat_t gyro_rotation(const calibration_t *c, uint32_t k, uint32_t span, vec3_t bias)
{
    quat_t q = half_rotation(&c->windows[k], bias);
    uint32_t j;
    for (j = k + 1u; j < k + span; j++) {
        vec3_t turn =
            vec3_sub(c->windows[j].rotation_rad, vec3_scale(bias, c->windows[j].duration_s));
        q = quat_multiply(q, quat_from_rotation_vector(turn));
    }
    return quat_multiply(q, half_rotation(&c->windows[k + span], bias));
}

/* The small-angle rotation vector of G^T D, G the gyro's and D the fitted relative rotation. */
static vec3_t bias_residual(const calibration_t *c, uint32_t k, vec3_t bias, float fitted[3][3])
{
    float gm[3][3], e[3][3];
    size_t i, j, l;
    quat_to_matrix(gyro_rotation(c, k, BIAS_SPAN, bias), gm);
    for (i = 0; i < 3; i++) {
        for (j = 0; j < 3; j++) {
            e[i][j] = 0.0f;
            for (l = 0; l < 3; l++) {
                e[i][j] += gm[l][i] * fitted[l][j];
            }
        }
    }
    return (vec3_t){0.5f * (e[2][1] - e[1][2]), 0.5f * (e[0][2] - e[2][0]),
                    0.5f * (e[1][0] - e[0][1])};
}

static bool span_contiguous(const calibration_t *c, uint32_t k)
{
    uint32_t j;
    if (!window_centred(c, k) || !window_centred(c, k + BIAS_SPAN)) {
        return false;
    }
    for (j = k + 1u; j <= k + BIAS_SPAN; j++) {
        if (!c->windows[j].follows_previous) {
            return false;
        }
    }
    return true;
}

/* One Gauss-Newton step on the bias; sigma gets its one standard deviation. */
static void fit_bias(fit_t *fit, const float *x, vec3_t *sigma)
{
    const calibration_t *c = fit->calibration;
    float a[PARAMS][PARAMS] = {{0.0f}}, b[PARAMS] = {0.0f};
    precise_sum_t square = {0.0f, 0.0f};
    geometry_t g;
    uint32_t k, spans = 0;
    size_t i, j;
    const float h = 1e-4f;
    geometry_of(fit, x, &g);
    for (k = 1; k + BIAS_SPAN + 1u < c->window_count; k += BIAS_SPAN) {
        float start[3][3], end[3][3], fitted[3][3];
        vec3_t e0, column[3];
        size_t l;
        if (!span_contiguous(c, k)) {
            continue;
        }
        if (!board_attitude(fit, &g, k, start) || !board_attitude(fit, &g, k + BIAS_SPAN, end)) {
            continue;
        }
        for (i = 0; i < 3; i++) {
            for (j = 0; j < 3; j++) {
                fitted[i][j] = 0.0f;
                for (l = 0; l < 3; l++) {
                    fitted[i][j] += start[l][i] * end[l][j];
                }
            }
        }
        e0 = bias_residual(c, k, fit->bias, fitted);
        for (i = 0; i < 3; i++) {
            vec3_t moved = fit->bias;
            (&moved.x)[i] += h;
            column[i] = vec3_scale(vec3_sub(bias_residual(c, k, moved, fitted), e0), 1.0f / h);
        }
        for (i = 0; i < 3; i++) {
            for (j = 0; j < 3; j++) {
                a[i][j] += vec3_dot(column[i], column[j]);
            }
            b[i] -= vec3_dot(column[i], e0);
        }
        precise_add(&square, vec3_dot(e0, e0));
        spans++;
    }
    *sigma = (vec3_t){INFINITY, INFINITY, INFINITY};
    if (spans < 2u) {
        return;
    }
    {
        float inverse_diagonal[3];
        for (i = 0; i < 3; i++) {
            float copy[PARAMS][PARAMS], unit[PARAMS] = {0.0f};
            memcpy(copy, a, sizeof copy);
            unit[i] = 1.0f;
            inverse_diagonal[i] = cholesky_solve(copy, unit, 3) ? unit[i] : INFINITY;
        }
        if (!cholesky_solve(a, b, 3)) {
            return;
        }
        fit->bias = vec3_add(fit->bias, (vec3_t){b[0], b[1], b[2]});
        {
            float variance = square.sum / (float)(3u * spans - 3u);
            *sigma = (vec3_t){sqrtf(variance * inverse_diagonal[0]),
                              sqrtf(variance * inverse_diagonal[1]),
                              sqrtf(variance * inverse_diagonal[2])};
        }
    }
}

/* ---------------------------------------------------------------- the solve */

static void start_values(const fit_t *fit, float scale, float *x)
{
    const estimator_config_t *n = &fit->calibration->nominal;
    memset(x, 0, PARAMS * sizeof *x);
    x[P_SHOULDER_X] = n->shoulder_m.x;
    x[P_SHOULDER_Y] = n->shoulder_m.y;
    x[P_SHOULDER_Z] = n->shoulder_m.z;
    x[P_UPPER_ARM] = n->upper_arm_m * scale;
    x[P_FOREARM] = n->forearm_m * scale;
    x[P_A_X] = n->accel_a_m.x;
    x[P_A_Y] = n->accel_a_m.y;
    x[P_A_Z] = n->accel_a_m.z;
    x[P_B_X] = n->accel_b_m.x;
    x[P_B_Y] = n->accel_b_m.y;
}

/* The farthest the wrist got from the nominal shoulder: no arm is shorter. Starting the
 * lengths there keeps every window inside the arm's reach, where the elbow angle (and the
 * fit's gradient) is not clipped; from lengths much too long a third of the fits fell into a
 * wrong minimum. */
static float reach_scale(const calibration_t *c)
{
    float reach = 0.0f;
    uint32_t k;
    for (k = 0; k < c->window_count; k++) {
        reach = fmaxf(reach, vec3_norm(vec3_sub(c->windows[k].wrist_m, c->nominal.shoulder_m)));
    }
    return reach / (c->nominal.upper_arm_m + c->nominal.forearm_m);
}

static void set_free(fit_t *fit, size_t count)
{
    size_t p;
    for (p = 0; p < PARAMS; p++) {
        fit->free[p] = p < count;
    }
}

static void covariance(fit_t *fit, const float *x, float sigma[PARAMS], float cov[3][3])
{
    normal_t normal;
    size_t p, q;
    set_free(fit, PARAMS);
    (void)evaluate(fit, x, &normal);
    for (p = 0; p < PARAMS; p++) {
        float copy[PARAMS][PARAMS], unit[PARAMS] = {0.0f};
        memcpy(copy, normal.normal, sizeof copy);
        unit[p] = 1.0f;
        if (!cholesky_solve(copy, unit, PARAMS)) {
            sigma[p] = INFINITY;
            continue;
        }
        sigma[p] = CORRELATION_SCALE * sqrtf(fmaxf(unit[p], 0.0f));
        if (p >= P_MOUNT_X && p <= P_MOUNT_Z) {
            for (q = P_MOUNT_X; q <= P_MOUNT_Z; q++) {
                cov[p - P_MOUNT_X][q - P_MOUNT_X] = CORRELATION_SCALE * CORRELATION_SCALE * unit[q];
            }
        }
    }
}

/* One sigma of each mount component from the rotation's covariance: q = exp(d) m, so
 * dq/dd_j = 1/2 (0, e_j) m. */
static quat_t mount_sigma(quat_t m, float cov[3][3])
{
    quat_t column[3] = {quat_multiply((quat_t){0.0f, 0.5f, 0.0f, 0.0f}, m),
                        quat_multiply((quat_t){0.0f, 0.0f, 0.5f, 0.0f}, m),
                        quat_multiply((quat_t){0.0f, 0.0f, 0.0f, 0.5f}, m)};
    float out[4];
    size_t i, j, l;
    for (i = 0; i < 4; i++) {
        float v = 0.0f;
        for (j = 0; j < 3; j++) {
            for (l = 0; l < 3; l++) {
                v += (&column[j].w)[i] * cov[j][l] * (&column[l].w)[i];
            }
        }
        out[i] = sqrtf(fmaxf(v, 0.0f));
    }
    return (quat_t){out[0], out[1], out[2], out[3]};
}

static uint32_t weak_reasons(const calibration_parameters_t *u)
{
    uint32_t reasons = 0;
    float mount_max = 0.0f;
    if (fmaxf(fmaxf(u->shoulder_m.x, u->shoulder_m.y), u->shoulder_m.z) > WEAK_SHOULDER_M) {
        reasons |= CALIBRATION_WEAK_SHOULDER;
    }
    if (u->upper_arm_m > WEAK_SEGMENT_M) {
        reasons |= CALIBRATION_WEAK_UPPER_ARM;
    }
    if (u->forearm_m > WEAK_SEGMENT_M) {
        reasons |= CALIBRATION_WEAK_FOREARM;
    }
    /* The vector part's sigma is half the rotation's. */
    mount_max = 2.0f * fmaxf(fmaxf(u->mount.x, u->mount.y), u->mount.z);
    if (mount_max > WEAK_MOUNT_RAD) {
        reasons |= CALIBRATION_WEAK_MOUNT;
    }
    if (u->accel_a_m.z > WEAK_POINT_AXIAL_M ||
        fmaxf(fmaxf(u->accel_a_m.x, u->accel_a_m.y), fmaxf(u->accel_b_m.x, u->accel_b_m.y)) >
            WEAK_POINT_RADIAL_M) {
        reasons |= CALIBRATION_WEAK_POINTS;
    }
    if (fmaxf(fmaxf(u->gyro_bias_radps.x, u->gyro_bias_radps.y), u->gyro_bias_radps.z) >
        WEAK_BIAS_RADPS) {
        reasons |= CALIBRATION_WEAK_BIAS;
    }
    return reasons;
}

void calibration_apply(const calibration_parameters_t *parameters, estimator_config_t *config)
{
    if (parameters == NULL || config == NULL) {
        return;
    }
    config->upper_arm_m = parameters->upper_arm_m;
    config->forearm_m = parameters->forearm_m;
    config->shoulder_m = parameters->shoulder_m;
    config->mount = parameters->mount;
    config->accel_a_m = parameters->accel_a_m;
    config->accel_b_m = parameters->accel_b_m;
}

void calibration_solve(calibration_t *calibration, calibration_result_t *result)
{
    calibration_solve_ticking(calibration, result, NULL, NULL);
}

void calibration_solve_ticking(calibration_t *calibration, calibration_result_t *result,
                               calibration_tick_t tick, void *context)
{
    fit_t fit;
    float x[PARAMS], best[PARAMS], sigma[PARAMS], mount_cov[3][3] = {{0.0f}};
    float best_cost = INFINITY, cost;
    vec3_t bias_sigma = {INFINITY, INFINITY, INFINITY};
    bool converged = true;
    int start, round;
    if (calibration == NULL || result == NULL) {
        return;
    }
    memset(result, 0, sizeof *result);
    result->samples_used = calibration->samples_used;
    result->windows_used = calibration->window_count;
    memset(&fit, 0, sizeof fit);
    fit.calibration = calibration;
    fit.tick = tick;
    fit.tick_context = context;
    fit.mount_start = calibration->nominal.mount;
    fit.separation_z_m = calibration->nominal.accel_b_m.z - calibration->nominal.accel_a_m.z;
    fit.sigma[0] = 2e-4f;
    fit.sigma[1] = 6e-3f;
    fit.sigma[2] = 1.2e-3f;
    if (calibration->samples_dropped > 0u) {
        result->reasons |= CALIBRATION_TRUNCATED;
    }
    if (calibration_collected_s(calibration) < CALIBRATION_MIN_DURATION_S) {
        result->reasons |= CALIBRATION_TOO_SHORT;
        start_values(&fit, 1.0f, x);
        memcpy(best, x, sizeof best);
        for (start = 0; start < PARAMS; start++) {
            sigma[start] = INFINITY;
        }
    } else {
        /* Stage 1, from two starts: the nominal lengths and the lengths the reach allows. */
        set_free(&fit, GEOMETRY_PARAMS);
        for (start = 0; start < 2; start++) {
            start_values(&fit, start == 0 ? 1.0f : reach_scale(calibration), x);
            reweigh(&fit, x);
            (void)minimise(&fit, x, &result->iterations, &cost);
            if (cost < best_cost) {
                best_cost = cost;
                memcpy(best, x, sizeof best);
            }
        }
        memcpy(x, best, sizeof x);
        /* Stage 2, everything, alternating with the bias the smoothing depends on. */
        set_free(&fit, PARAMS);
        for (round = 0; round < BIAS_ROUNDS; round++) {
            reweigh(&fit, x);
            converged = minimise(&fit, x, &result->iterations, &cost);
            fit_bias(&fit, x, &bias_sigma);
        }
        reweigh(&fit, x);
        converged = minimise(&fit, x, &result->iterations, &cost) && converged;
        memcpy(best, x, sizeof best);
        covariance(&fit, x, sigma, mount_cov);
        if (!converged) {
            result->reasons |= CALIBRATION_NOT_CONVERGED;
        }
    }
    {
        calibration_parameters_t *v = &result->value, *u = &result->uncertainty;
        geometry_t g;
        geometry_of(&fit, best, &g);
        v->upper_arm_m = g.upper_arm;
        v->forearm_m = g.forearm;
        v->shoulder_m = g.shoulder;
        v->mount = fitted_mount(&fit, best);
        v->accel_a_m = g.point_a;
        v->accel_b_m = g.point_b;
        v->gyro_bias_radps = fit.bias;
        v->time_offset_s = g.time_offset;
        u->upper_arm_m = sigma[P_UPPER_ARM];
        u->forearm_m = sigma[P_FOREARM];
        u->shoulder_m = (vec3_t){sigma[P_SHOULDER_X], sigma[P_SHOULDER_Y], sigma[P_SHOULDER_Z]};
        u->mount = (result->reasons & CALIBRATION_TOO_SHORT) != 0u
                       ? (quat_t){INFINITY, INFINITY, INFINITY, INFINITY}
                       : mount_sigma(v->mount, mount_cov);
        u->accel_a_m = (vec3_t){sigma[P_A_X], sigma[P_A_Y], sigma[P_A_Z]};
        u->accel_b_m = (vec3_t){sigma[P_B_X], sigma[P_B_Y], sigma[P_A_Z]};
        /* The spans share no data: no correlation to scale for. */
        u->gyro_bias_radps = bias_sigma;
        u->time_offset_s = sigma[P_TIME_OFFSET];
        result->residual_rad = fit.sigma[0];
        if ((result->reasons & CALIBRATION_TOO_SHORT) == 0u) {
            estimator_config_t applied = calibration->nominal;
            result->reasons |= weak_reasons(u);
            if (!(fit.sigma[0] <= MAX_RESIDUAL_RAD)) {
                result->reasons |= CALIBRATION_RESIDUAL_HIGH;
            }
            calibration_apply(v, &applied);
            if (estimator_config_check(&applied, NULL) != ESTIMATOR_OK) {
                result->reasons |= CALIBRATION_IMPLAUSIBLE;
            }
        }
    }
}

bool calibration_good(const calibration_result_t *result)
{
    return result != NULL && (result->reasons & ~(uint32_t)CALIBRATION_TRUNCATED) == 0u;
}

const char *calibration_reason_text(uint32_t reason)
{
    switch (reason) {
        case CALIBRATION_TOO_SHORT:
            return "too little movement collected (at least 30 s of reaching are needed)";
        case CALIBRATION_NOT_CONVERGED:
            return "the fit did not converge";
        case CALIBRATION_RESIDUAL_HIGH:
            return "the measurements do not fit the arm model (a band slipping, a moving shoulder, "
                   "or a wrong minimum)";
        case CALIBRATION_WEAK_SHOULDER:
            return "shoulder_m poorly observed: reach in more directions";
        case CALIBRATION_WEAK_UPPER_ARM:
            return "upper_arm_m poorly observed: raise and lower the arm more";
        case CALIBRATION_WEAK_FOREARM:
            return "forearm_m poorly observed: the elbow barely moved";
        case CALIBRATION_WEAK_MOUNT:
            return "mount poorly observed: the elbow or the humeral rotation barely moved";
        case CALIBRATION_WEAK_POINTS:
            return "accelerometer positions poorly observed: too slow to show the lever arm";
        case CALIBRATION_WEAK_BIAS:
            return "gyro bias poorly observed";
        case CALIBRATION_IMPLAUSIBLE:
            return "the result is outside what the estimator accepts";
        case CALIBRATION_TRUNCATED:
            return "the session was longer than the store: only its start was used";
        default:
            return "unknown reason";
    }
}
