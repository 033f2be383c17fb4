/* The fixed-point Kalman filter (armpose/fixed/fixed_ekf.h) driven side by side with the
 * float one (ekf.c) and with the same algorithm in double, over one synthetic session: a
 * smooth rate trajectory to ~2 rad/s, gyro = rate + bias + white noise, attitude
 * measurements from the true attitude with noise drawn from the information a Gauss-Newton
 * fit would report, dt changes and gaps, unusable gyro axes, isotropic updates and a gated
 * stretch with no attitude update.
 *
 * The double filter is the reference of the algorithm both builds implement: what each
 * build loses to its own arithmetic is its distance from it, and the fixed build is to
 * stay at least as close as the float one. Every bound printed beside its measured worst
 * is about 1.5x that worst, rounded. */
#include "test_support.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "armpose/ekf.h"
#include "armpose/fixed/fixed_ekf.h"
#include "armpose/fixed/fixed_math.h"
#include "reference_filter.h"

#define PI 3.14159265358979323846
#define N EKF_STATE_SIZE
#define LSB30 (1.0 / 1073741824.0)
#define LSB26 (1.0 / 67108864.0)

/* estimator_config_default, as floats: every build starts from the same float values. */
static const ekf_process_noise_t NOISE = {0.5f, 1.5f, 1e-5f, 1e-6f};
static const float GYRO_SIGMA = 7e-3f;
static const float ATTITUDE_SIGMA = 1e-3f;
static const float INITIAL_VAR[3] = {1.0f, 0.03f * 0.03f, 1e-4f};

static void report(const char *what, double worst, double bound, const char *unit)
{
    print_message("%-44s max %.3g %s (bound %.3g)\n", what, worst, unit, bound);
    assert_true(worst <= bound);
}

/* ---- Double-precision reference: ekf.c's algorithm, rows applied one at a time --------- */

typedef struct {
    double x[N];
    double p[N][N];
} ekf_d;

static quat_d quat_of_d(const ekf_d *e)
{
    return (quat_d){e->x[6], e->x[7], e->x[8], e->x[9]};
}

static void set_quat_d(ekf_d *e, quat_d q)
{
    e->x[6] = q.w;
    e->x[7] = q.x;
    e->x[8] = q.y;
    e->x[9] = q.z;
}

static void init_d(ekf_d *e, quat_d q)
{
    memset(e, 0, sizeof *e);
    set_quat_d(e, q);
    for (int i = 0; i < N; i++) {
        e->p[i][i] = (double)INITIAL_VAR[i < 3 ? 0 : i < 6 ? 1 : 2];
    }
}

static void predict_rate_d(ekf_d *e, double dt)
{
    double a = exp(-dt / (double)NOISE.rate_time_constant_s);
    double sigma = (double)NOISE.rate_sigma_radps, walk = (double)NOISE.bias_walk_radps_rthz;
    reference_predict_rate(e->x, e->p, a, sigma * sigma * (1 - a * a), walk * walk * dt);
}

/* Dense F P F^T: independent of the block formulas both builds use. */
static void propagate_d(ekf_d *e, double dt)
{
    quat_d q = quat_of_d(e);
    double rv[3] = {e->x[0] * dt, e->x[1] * dt, e->x[2] * dt};
    quat_d dq = quat_d_from_rotation_vector(rv);
    double f[N][N], qd[N] = {0}, qwalk = (double)NOISE.quat_walk_rthz;
    for (int i = 6; i < N; i++) {
        qd[i] = qwalk * qwalk * dt;
    }
    reference_attitude_transition(q, dq, dt, f);
    reference_sandwich(f, e->p, qd, e->p);
    set_quat_d(e, quat_d_multiply(q, dq));
}

static void update_gyro_d(ekf_d *e, const double gyro[3], double var, const bool use[3])
{
    for (int i = 0; i < 3; i++) {
        if (use[i]) {
            double h[N] = {0};
            h[i] = h[3 + i] = 1.0;
            reference_update_row(e->x, e->p, h, var, gyro[i] - e->x[i] - e->x[3 + i]);
        }
    }
}

static quat_d align_d(quat_d a, quat_d q)
{
    double dot = a.w * q.w + a.x * q.x + a.y * q.y + a.z * q.z;
    return dot < 0 ? (quat_d){-a.w, -a.x, -a.y, -a.z} : a;
}

static void update_attitude_d(ekf_d *e, quat_d a, double var)
{
    a = align_d(a, quat_of_d(e));
    const double z[4] = {a.w, a.x, a.y, a.z};
    for (int j = 0; j < 4; j++) {
        double h[N] = {0};
        h[6 + j] = 1.0;
        reference_update_row(e->x, e->p, h, var, z[j] - e->x[6 + j]);
    }
    set_quat_d(e, quat_d_normalise(quat_of_d(e)));
}

static void cholesky_d(const double a[3][3], double c[3][3])
{
    for (int j = 0; j < 3; j++) {
        for (int i = 0; i < 3; i++) {
            c[j][i] = 0.0;
        }
    }
    for (int j = 0; j < 3; j++) {
        for (int i = j; i < 3; i++) {
            double s = a[i][j];
            for (int k = 0; k < j; k++) {
                s -= c[i][k] * c[j][k];
            }
            c[i][j] = i == j ? sqrt(s) : s / c[j][j];
        }
    }
}

static void update_information_d(ekf_d *e, quat_d a, const double info[3][3])
{
    double c[3][3];
    cholesky_d(info, c);
    quat_d q = quat_of_d(e);
    a = align_d(a, q);
    const double m[3][4] = {{-q.x, q.w, q.z, -q.y}, {-q.y, -q.z, q.w, q.x}, {-q.z, q.y, -q.x, q.w}};
    const double z[4] = {a.w, a.x, a.y, a.z};
    for (int i = 0; i < 3; i++) {
        double h[N] = {0};
        for (int j = 0; j < 4; j++) {
            for (int k = i; k < 3; k++) {
                h[6 + j] += c[k][i] * m[k][j];
            }
        }
        double innovation = 0;
        for (int j = 0; j < 4; j++) {
            innovation += h[6 + j] * (z[j] - e->x[6 + j]);
        }
        reference_update_row(e->x, e->p, h, 1.0, innovation);
    }
    set_quat_d(e, quat_d_normalise(quat_of_d(e)));
}

/* ---- Conversions and measures ------------------------------------------------------- */

static fx_quat_t to_fx_quat(quat_d q)
{
    return (fx_quat_t){fx_from_double(q.w, 30), fx_from_double(q.x, 30), fx_from_double(q.y, 30),
                       fx_from_double(q.z, 30)};
}

static quat_d from_fx_quat(fx_quat_t q)
{
    return (quat_d){q.w * LSB30, q.x * LSB30, q.y * LSB30, q.z * LSB30};
}

static quat_d from_float_quat(quat_t q)
{
    return (quat_d){(double)q.w, (double)q.x, (double)q.y, (double)q.z};
}

/* Rotation angle between a and b, either sign of each: 2 atan2(|vec(a* b)|, |w|), which
 * keeps its precision for the 1e-8 rad differences measured here (acos would not). */
static double angle_between(quat_d a, quat_d b)
{
    quat_d r = quat_d_multiply((quat_d){a.w, -a.x, -a.y, -a.z}, b);
    return 2.0 * atan2(sqrt(r.x * r.x + r.y * r.y + r.z * r.z), fabs(r.w));
}

static double norm_error(fx_quat_t q)
{
    quat_d d = from_fx_quat(q);
    return fabs(sqrt(d.w * d.w + d.x * d.x + d.y * d.y + d.z * d.z) - 1.0);
}

/* A double matrix in fx_attitude_fit_t's form: int32 entries, the largest in
 * [2^29, 2^30), times 2^exp. */
static int to_fx_information(const double info[3][3], int32_t out[3][3])
{
    double top = 0;
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            top = fmax(top, fabs(info[i][j]));
        }
    }
    int e;
    (void)frexp(top, &e); /* top in [2^(e-1), 2^e) */
    int exp = e - 30;
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            out[i][j] = fx_from_double(ldexp(info[i][j], -exp), 0);
        }
    }
    return exp;
}

static double gaussian(test_rng_t *rng)
{
    /* Box-Muller; 1 - u keeps the logarithm finite. */
    double u = 1.0 - (double)test_uniform(rng, 0.0f, 1.0f);
    double v = (double)test_uniform(rng, 0.0f, 1.0f);
    return sqrt(-2.0 * log(u)) * cos(2.0 * PI * v);
}

/* Smooth body rate, |rate| up to ~2.1 rad/s. */
static void true_rate(double t, double rate[3])
{
    rate[0] = 1.2 * sin(2 * PI * 0.31 * t);
    rate[1] = 0.9 * sin(2 * PI * 0.17 * t + 1.0);
    rate[2] = 1.5 * sin(2 * PI * 0.23 * t + 2.0);
}

/* dt of step k (s): 1 kHz with a 500 Hz and a 2 kHz stretch and single gaps of 5 and
 * 20 ms, so that the cached process model is recomputed both ways and on isolated
 * steps. */
static double step_dt(double t, long k)
{
    if (t >= 8.0 && t < 9.0) {
        return 2e-3;
    }
    if (t >= 15.0 && t < 16.0) {
        return 5e-4;
    }
    if (k % 4999 == 4998) {
        return 5e-3;
    }
    if (k % 7919 == 7918) {
        return 2e-2;
    }
    return 1e-3;
}

typedef enum {
    ATTITUDE_INFORMATION,
    ATTITUDE_ISOTROPIC,
    ATTITUDE_GATED
} attitude_mode_t;

static attitude_mode_t attitude_mode(double t)
{
    if (t >= 10.0 && t < 12.0) {
        return ATTITUDE_ISOTROPIC;
    }
    if ((t >= 25.0 && t < 25.3) || (t >= 4.0 && t < 4.05)) {
        return ATTITUDE_GATED;
    }
    return ATTITUDE_INFORMATION;
}

static void usable_axes(double t, bool use[3])
{
    use[0] = !(t >= 20.0 && t < 20.5) && !(t >= 12.5 && t < 12.8);
    use[1] = !(t >= 5.0 && t < 6.0) && !(t >= 12.5 && t < 12.8);
    use[2] = !(t >= 20.0 && t < 20.5) && !(t >= 12.5 && t < 12.8);
}

/* ---- The side-by-side run ----------------------------------------------------------- */

/* One sample's inputs, in the form each build takes them. */
typedef struct {
    double dt;
    fx_time_t fx_dt;
    double gyro[3]; /* the float build's values, widened */
    float gyro_f[3];
    fx_vec3_t gyro_fx;
    bool use[3];
    attitude_mode_t mode;
    quat_d measured;
    quat_t measured_f;
    fx_quat_t measured_fx;
    double info[3][3]; /* the float build's values, widened */
    float info_f[3][3];
    int32_t info_fx[3][3];
    int info_exp;
} sample_t;

static void step_d(ekf_d *e, const sample_t *s, double gyro_var, double attitude_var)
{
    predict_rate_d(e, s->dt);
    update_gyro_d(e, s->gyro, gyro_var, s->use);
    propagate_d(e, s->dt);
    if (s->mode == ATTITUDE_INFORMATION) {
        update_information_d(e, s->measured, (const double(*)[3])s->info);
    } else if (s->mode == ATTITUDE_ISOTROPIC) {
        update_attitude_d(e, s->measured, attitude_var);
    }
}

static void from_fixed(ekf_d *e, const fx_ekf_t *fx)
{
    for (int i = 0; i < 3; i++) {
        e->x[i] = fx->rate[i] * LSB26;
        e->x[3 + i] = fx->bias[i] * LSB26;
    }
    set_quat_d(e, from_fx_quat(fx->q));
    for (int i = 0; i < N; i++) {
        for (int j = 0; j < N; j++) {
            e->p[i][j] = fx_scaled_to_double(fx_cov_get(&fx->cov, i, j));
        }
    }
}

/* The next sample of the session, the truth q_true moved over its interval. */
static void next_sample(test_rng_t *rng, long k, double *t, quat_d *q_true, sample_t *s)
{
    static const double bias_true[3] = {0.02, -0.012, 0.017};
    s->dt = step_dt(*t, k);
    s->fx_dt = fx_from_double(s->dt, FX_TIME_FRAC);
    /* The truth over the interval: the mean rate is what the gyro reports (ekf.h). */
    double rate[3], rv[3];
    true_rate(*t + 0.5 * s->dt, rate);
    for (int i = 0; i < 3; i++) {
        rv[i] = rate[i] * s->dt;
    }
    *q_true = quat_d_normalise(quat_d_multiply(*q_true, quat_d_from_rotation_vector(rv)));
    *t += s->dt;
    int32_t gyro_fx[3];
    for (int i = 0; i < 3; i++) {
        double gyro = rate[i] + bias_true[i] + (double)GYRO_SIGMA * gaussian(rng);
        s->gyro_f[i] = (float)gyro;
        gyro_fx[i] = fx_from_double(gyro, FX_RATE_FRAC);
        s->gyro[i] = (double)s->gyro_f[i];
    }
    s->gyro_fx = (fx_vec3_t){gyro_fx[0], gyro_fx[1], gyro_fx[2]};
    usable_axes(*t, s->use);
    s->mode = attitude_mode(*t);

    /* A fit's information at the true attitude: gravity in upper-arm axes and a wrist from
     * a slowly moving elbow. */
    quat_d q = *q_true;
    double g[3] = {2 * (q.x * q.z - q.w * q.y) * 9.81, 2 * (q.y * q.z + q.w * q.x) * 9.81,
                   (1 - 2 * (q.x * q.x + q.y * q.y)) * 9.81};
    double elbow = 0.6 * sin(2 * PI * 0.05 * *t);
    double w0[3] = {0.27 * cos(elbow), 0.0, -0.30 - 0.27 * sin(elbow)};
    test_fit_information_d(g, w0, s->info);
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            s->info_f[i][j] = (float)s->info[i][j];
            s->info[i][j] = (double)s->info_f[i][j];
        }
    }
    s->info_exp = to_fx_information((const double(*)[3])s->info, s->info_fx);

    /* Measurement noise of the information's covariance in Gibbs-vector units,
     * v = C^-T w with w ~ N(0, I); isotropic sigma for the isotropic updates. */
    double v[3];
    if (s->mode == ATTITUDE_ISOTROPIC) {
        for (int i = 0; i < 3; i++) {
            v[i] = (double)ATTITUDE_SIGMA * gaussian(rng);
        }
    } else {
        double c[3][3], w[3];
        cholesky_d((const double(*)[3])s->info, c);
        for (int i = 0; i < 3; i++) {
            w[i] = gaussian(rng);
        }
        for (int i = 2; i >= 0; i--) {
            double sum = w[i];
            for (int j = i + 1; j < 3; j++) {
                sum -= c[j][i] * v[j];
            }
            v[i] = sum / c[i][i];
        }
    }
    s->measured = quat_d_normalise(quat_d_multiply(*q_true, (quat_d){1.0, v[0], v[1], v[2]}));
    /* Both signs of the double cover reach the filters. */
    if (k % 3 == 0) {
        s->measured = (quat_d){-s->measured.w, -s->measured.x, -s->measured.y, -s->measured.z};
    }
    s->measured_f = (quat_t){(float)s->measured.w, (float)s->measured.x, (float)s->measured.y,
                             (float)s->measured.z};
    s->measured_fx = to_fx_quat(s->measured);
}

/* Worst |difference|; the rate of an axis without its gyro sample (use false) apart: it is
 * then observed through the attitude alone, whose difference it amplifies by ~2 / dt. */
typedef struct {
    double angle, rate, rate_unobserved, bias;
} state_error_t;

static void track(state_error_t *worst, const bool use[3], quat_d qa, const double ra[3],
                  const double ba[3], quat_d qb, const double rb[3], const double bb[3])
{
    worst->angle = fmax(worst->angle, angle_between(qa, qb));
    for (int i = 0; i < 3; i++) {
        double d = fabs(ra[i] - rb[i]);
        if (use[i]) {
            worst->rate = fmax(worst->rate, d);
        } else {
            worst->rate_unobserved = fmax(worst->rate_unobserved, d);
        }
        worst->bias = fmax(worst->bias, fabs(ba[i] - bb[i]));
    }
}

static void print_errors(const char *what, const state_error_t *e)
{
    print_message("  %-30s angle %.3g rad, rate %.3g (unobserved axis %.3g), bias %.3g rad/s\n",
                  what, e->angle, e->rate, e->rate_unobserved, e->bias);
}

static void fx_init_default(fx_ekf_t *fx, quat_d q)
{
    fx_ekf_init(fx, to_fx_quat(q), fx_scaled_from_double((double)INITIAL_VAR[0]),
                fx_scaled_from_double((double)INITIAL_VAR[1]),
                fx_scaled_from_double((double)INITIAL_VAR[2]));
}

static void fx_step(fx_ekf_t *fx, const fx_ekf_process_noise_t *noise, const sample_t *s,
                    fx_scaled_t gyro_var, fx_scaled_t attitude_var, long *refused)
{
    fx_ekf_predict_rate(fx, noise, s->fx_dt);
    fx_ekf_update_gyro(fx, s->gyro_fx, gyro_var, s->use);
    fx_ekf_propagate_attitude(fx, s->fx_dt);
    if (s->mode == ATTITUDE_INFORMATION) {
        *refused += !fx_ekf_update_attitude_information(
            fx, s->measured_fx, (const int32_t(*)[3])s->info_fx, s->info_exp);
    } else if (s->mode == ATTITUDE_ISOTROPIC) {
        fx_ekf_update_attitude(fx, s->measured_fx, attitude_var);
    }
}

/* Three double filters explain the fixed build's distance from the algorithm:
 *   ref     the algorithm in double, from the same start: the total;
 *   hybrid  double state, but the fixed filter's covariance copied in after every step: the
 *           state arithmetic's share (states in Q5.26 / Q1.30, the rotation vector, the rows,
 *           the corrections dx), without the gain differences of fixed_cov's covariance;
 *   one     the fixed filter's own state and covariance, advanced one step in double: the
 *           error a single step adds. */
static void test_side_by_side(void **state)
{
    (void)state;
    const double seconds = 30.0;
    test_rng_t rng = test_rng_seeded(41);

    fx_ekf_process_noise_t fx_noise;
    fx_ekf_process_noise_from_float(&fx_noise, &NOISE);
    const float gyro_var = GYRO_SIGMA * GYRO_SIGMA;
    const float attitude_var = ATTITUDE_SIGMA * ATTITUDE_SIGMA;
    const fx_scaled_t fx_gyro_var = fx_scaled_from_double((double)gyro_var);
    const fx_scaled_t fx_attitude_var = fx_scaled_from_double((double)attitude_var);

    quat_d q_true = quat_d_normalise((quat_d){0.8, 0.2, -0.4, 0.4});
    static ekf_d ref, hybrid, one;
    ekf_t flt;
    fx_ekf_t fx;
    init_d(&ref, q_true);
    init_d(&hybrid, q_true);
    ekf_init(&flt, (quat_t){(float)q_true.w, (float)q_true.x, (float)q_true.y, (float)q_true.z},
             INITIAL_VAR[0], INITIAL_VAR[1], INITIAL_VAR[2]);
    fx_init_default(&fx, q_true);

    /* After the first second (the 1 -> 5e-5 collapse of the rate variance and the first
     * attitude fixes are over), and over the whole run. */
    state_error_t fx_vs_ref = {0}, float_vs_ref = {0}, fx_vs_float = {0}, fx_vs_hybrid = {0};
    state_error_t fx_vs_one = {0}, fx_vs_ref_all = {0}, float_vs_ref_all = {0};
    double worst_norm = 0.0, worst_norm_updated = 0.0, worst_norm_float = 0.0;
    double worst_p_fx = 0.0, worst_p_float = 0.0, worst_true_fx = 0.0, worst_true_ref = 0.0;
    long steps = 0, dt_changes = 0, refused = 0;
    fx_time_t last_dt = 0;
    double t = 0.0;
    for (long k = 0; t < seconds; k++, steps++) {
        sample_t s;
        next_sample(&rng, k, &t, &q_true, &s);
        dt_changes += s.fx_dt != last_dt;
        last_dt = s.fx_dt;
        bool sampled = k % 10 == 0;
        if (sampled) {
            from_fixed(&one, &fx);
            step_d(&one, &s, (double)gyro_var, (double)attitude_var);
        }

        step_d(&ref, &s, (double)gyro_var, (double)attitude_var);
        step_d(&hybrid, &s, (double)gyro_var, (double)attitude_var);
        ekf_predict_rate(&flt, &NOISE, (float)s.dt);
        ekf_update_gyro(&flt, (vec3_t){s.gyro_f[0], s.gyro_f[1], s.gyro_f[2]}, gyro_var, s.use);
        ekf_propagate_attitude(&flt, (float)s.dt);
        if (s.mode == ATTITUDE_INFORMATION) {
            refused += !ekf_update_attitude_information(&flt, s.measured_f, s.info_f);
        } else if (s.mode == ATTITUDE_ISOTROPIC) {
            ekf_update_attitude(&flt, s.measured_f, attitude_var);
        }
        fx_step(&fx, &fx_noise, &s, fx_gyro_var, fx_attitude_var, &refused);

        double norm = norm_error(fx.q);
        worst_norm = fmax(worst_norm, norm);
        if (s.mode != ATTITUDE_GATED) {
            worst_norm_updated = fmax(worst_norm_updated, norm);
        }
        quat_d qf = from_float_quat(ekf_attitude(&flt)), qx = from_fx_quat(fx.q);
        worst_norm_float =
            fmax(worst_norm_float,
                 fabs(sqrt(qf.w * qf.w + qf.x * qf.x + qf.y * qf.y + qf.z * qf.z) - 1.0));
        double rate_f[3], bias_f[3], rate_x[3], bias_x[3];
        for (int i = 0; i < 3; i++) {
            rate_f[i] = (double)flt.x[EKF_RATE + i];
            bias_f[i] = (double)flt.x[EKF_BIAS + i];
            rate_x[i] = fx.rate[i] * LSB26;
            bias_x[i] = fx.bias[i] * LSB26;
        }
        quat_d qr = quat_of_d(&ref);
        track(&fx_vs_ref_all, s.use, qx, rate_x, bias_x, qr, ref.x, ref.x + 3);
        track(&float_vs_ref_all, s.use, qf, rate_f, bias_f, qr, ref.x, ref.x + 3);
        if (sampled) {
            track(&fx_vs_one, s.use, qx, rate_x, bias_x, quat_of_d(&one), one.x, one.x + 3);
        }
        if (t >= 1.0) {
            track(&fx_vs_ref, s.use, qx, rate_x, bias_x, qr, ref.x, ref.x + 3);
            track(&float_vs_ref, s.use, qf, rate_f, bias_f, qr, ref.x, ref.x + 3);
            track(&fx_vs_float, s.use, qx, rate_x, bias_x, qf, rate_f, bias_f);
            track(&fx_vs_hybrid, s.use, qx, rate_x, bias_x, quat_of_d(&hybrid), hybrid.x,
                  hybrid.x + 3);
            worst_true_fx = fmax(worst_true_fx, angle_between(qx, q_true));
            worst_true_ref = fmax(worst_true_ref, angle_between(qr, q_true));
        }
        for (int i = 0; i < N; i++) {
            for (int j = 0; j < N; j++) {
                hybrid.p[i][j] = fx_scaled_to_double(fx_cov_get(&fx.cov, i, j));
            }
        }

        if (k % 50 != 0) {
            continue;
        }
        for (int i = 0; i < N; i++) {
            for (int j = 0; j < N; j++) {
                assert_int_equal(fx.cov.m[i][j], fx.cov.m[j][i]); /* exactly symmetric */
                if (t < 1.0) {
                    continue;
                }
                double scale = sqrt(ref.p[i][i] * ref.p[j][j]);
                worst_p_fx = fmax(worst_p_fx, fabs(hybrid.p[i][j] - ref.p[i][j]) / scale);
                worst_p_float =
                    fmax(worst_p_float, fabs((double)flt.p[i][j] - ref.p[i][j]) / scale);
            }
        }
    }
    assert_int_equal(refused, 0);
    assert_true(dt_changes >= 8);

    print_message("side by side, %ld steps over %.0f s, %ld dt changes; worst differences:\n",
                  steps, seconds, dt_changes);
    print_message(" t >= 1 s:\n");
    print_errors("fixed - double", &fx_vs_ref);
    print_errors("float - double", &float_vs_ref);
    print_errors("fixed - float", &fx_vs_float);
    print_errors("fixed - double with fixed P", &fx_vs_hybrid);
    print_message(" whole run, from the initial transient on:\n");
    print_errors("fixed - double", &fx_vs_ref_all);
    print_errors("float - double", &float_vs_ref_all);
    print_errors("one step, fixed - double", &fx_vs_one);
    print_message("  estimation error against the truth: double %.3g rad, fixed %.3g rad\n",
                  worst_true_ref, worst_true_fx);
    print_message("  P_ij error / sqrt(P_ii P_jj) against double: fixed %.3g, float %.3g\n",
                  worst_p_fx, worst_p_float);
    print_message("  |q| - 1 in the gated stretches: float %.3g\n", worst_norm_float);

    /* Total, fixed - double. The attitude difference comes from the covariance: with the
     * fixed P copied into the double filter (hybrid) it drops from 5.5e-6 to 7.8e-7, i.e.
     * the gains of fixed_cov's P (its P_ij are within 3.8e-3 of sigma_i sigma_j, float's
     * within 3.4e-2) weight the measurements of the weakly observed swivel axis, which the
     * filter averages over seconds, differently. The bias difference is the Q5.26 state:
     * rounding the double filter's bias to Q5.26 after every row alone gives 8e-7 (angle
     * 5e-7), the bias corrections being ~10 LSB per step. The rate of an observed axis
     * follows gyro - bias, so its difference is the bias's. */
    report("fixed - double: attitude angle", fx_vs_ref.angle, 8e-6, "rad");
    report("fixed - double: rate, gyro axis used", fx_vs_ref.rate, 4e-6, "rad/s");
    report("fixed - double: rate, gyro axis unused", fx_vs_ref.rate_unobserved, 2.3e-4, "rad/s");
    report("fixed - double: bias", fx_vs_ref.bias, 2.3e-6, "rad/s");
    /* The covariance's share taken out: what the fixed state arithmetic loses (fixed_ekf.c's
     * Q formats, rotation vector and rows, and fx_cov_update's dx). */
    report("fixed - hybrid: attitude angle", fx_vs_hybrid.angle, 1.2e-6, "rad");
    report("fixed - hybrid: rate, gyro axis used", fx_vs_hybrid.rate, 2.5e-6, "rad/s");
    report("fixed - hybrid: rate, gyro axis unused", fx_vs_hybrid.rate_unobserved, 4e-5, "rad/s");
    report("fixed - hybrid: bias", fx_vs_hybrid.bias, 2.5e-6, "rad/s");
    /* One step from the same state and covariance: ~20 Q1.30 LSB of attitude, the scale of
     * fx_cov_update's dx precision (README.md: 1.9e-7 of sqrt(P_ii), and the quaternion
     * group's P_ii holds the never-observed radial variance, ~1e-4); an axis without its
     * gyro sample gets its rate from the attitude innovation, ~2 / dt times its rounding. */
    report("one step: attitude angle", fx_vs_one.angle, 3.5e-8, "rad");
    report("one step: rate, gyro axis used", fx_vs_one.rate, 1.3e-7, "rad/s");
    report("one step: rate, gyro axis unused", fx_vs_one.rate_unobserved, 2.2e-6, "rad/s");
    report("one step: bias", fx_vs_one.bias, 4e-8, "rad/s");
    /* Fixed against float: float's own distance from double (above) dominates it. */
    report("fixed - float: attitude angle", fx_vs_float.angle, 7.5e-5, "rad");
    report("fixed - float: rate, gyro axis used", fx_vs_float.rate, 4.2e-5, "rad/s");
    report("fixed - float: rate, gyro axis unused", fx_vs_float.rate_unobserved, 4.8e-4, "rad/s");
    report("fixed - float: bias", fx_vs_float.bias, 4.2e-5, "rad/s");
    /* After an attitude update: fx_quat_normalise's own bound (README.md, 4e-9). Without
     * updates (gated, 0.3 s) the norm drifts by the rounding of dq's cosine, which is the
     * same for a slowly varying rate from step to step: ~2e-10 per step, as ekf.c does
     * not renormalise there either (float drifts 2.0e-6 over the same stretch). */
    report("fixed |q| - 1 after attitude updates", worst_norm_updated, 4e-9, "");
    report("fixed |q| - 1, gated stretches included", worst_norm, 9e-8, "");
    report("fixed - double: P_ij / sqrt(P_ii P_jj)", worst_p_fx, 6e-3, "");
    /* At least as close to the algorithm as the float build, by a margin. */
    assert_true(fx_vs_ref.angle * 4.0 < float_vs_ref.angle);
    assert_true(fx_vs_ref.bias * 4.0 < float_vs_ref.bias);
    assert_true(fx_vs_ref.rate < float_vs_ref.rate);
    assert_true(worst_norm * 4.0 < worst_norm_float);
}

/* The discrete process model, recomputed exactly when dt changes. decay against exp(-dt/tau)
 * for the dt the filter has: the Q5.26 argument of fx_exp_neg (half an LSB, 7.5e-9) is the
 * limit. rate_var against sigma^2 (1 - a^2) for the decay a it is used with, which keeps the
 * stationary variance sigma^2 whatever a's rounding; the walks against walk^2 dt. */
static void test_process_model(void **state)
{
    (void)state;
    fx_ekf_process_noise_t noise;
    fx_ekf_process_noise_from_float(&noise, &NOISE);
    fx_ekf_t fx;
    fx_init_default(&fx, (quat_d){1, 0, 0, 0});
    const double dts[] = {1e-3, 1e-3, 2e-3, 5e-4, 1.0 / 1024.0, 0.02, 0.1, 0.1, 1e-3, 1e-5};
    double worst_decay = 0, worst_rate_var = 0, worst_walk = 0, worst_stationary = 0;
    for (size_t i = 0; i < sizeof dts / sizeof dts[0]; i++) {
        fx_time_t dt = fx_from_double(dts[i], FX_TIME_FRAC);
        bool same = dt == fx.cached_dt;
        const fx_scaled_t marker = {12345 << 16, -77};
        fx.rate_var = marker;
        fx_ekf_predict_rate(&fx, &noise, dt);
        if (same) {
            assert_memory_equal(&fx.rate_var, &marker, sizeof marker); /* not recomputed */
            continue;
        }
        assert_int_equal(fx.cached_dt, dt);
        double d = fx_to_double(dt, FX_TIME_FRAC);
        double tau = (double)NOISE.rate_time_constant_s, sigma = (double)NOISE.rate_sigma_radps;
        double walk = (double)NOISE.bias_walk_radps_rthz, qwalk = (double)NOISE.quat_walk_rthz;
        double a = fx_to_double(fx.rate_decay, 30);
        worst_decay = fmax(worst_decay, fabs(a - exp(-d / tau)));
        double rate_var = fx_scaled_to_double(fx.rate_var);
        worst_rate_var = fmax(worst_rate_var, fabs(rate_var / (sigma * sigma * (1 - a * a)) - 1));
        double exact = -expm1(-2 * d / tau) * sigma * sigma;
        worst_stationary = fmax(worst_stationary, fabs(rate_var / exact - 1));
        worst_walk =
            fmax(worst_walk, fabs(fx_scaled_to_double(fx.bias_var) / (walk * walk * d) - 1));
        worst_walk =
            fmax(worst_walk, fabs(fx_scaled_to_double(fx.quat_var) / (qwalk * qwalk * d) - 1));
    }
    print_message("rate_var against sigma^2 (1 - exp(-2 dt / tau)): %.3g relative (dt 1e-5 to 0.1;"
                  " the decay's rounding over 1 - a^2)\n",
                  worst_stationary);
    report("decay exp(-dt / tau)", worst_decay, 1.1e-8, "");
    report("rate_var / sigma^2 (1 - a^2) - 1", worst_rate_var, 1.6e-9, "");
    report("bias_var, quat_var (relative)", worst_walk, 2e-9, "");
}

/* An information that is not positive definite is refused and changes nothing, as in
 * ekf.c: indefinite, singular (an exact zero pivot), zero, a negative diagonal. */
/* Innovations of exactly zero on every row (gyro reading rate + bias, as on the first steps
 * at rest): no correction, the covariance still reduced. The correction's shift was once
 * computed from a sentinel exponent here, a signed overflow that -O3 happened to hide. */
static void test_zero_innovation(void **state)
{
    (void)state;
    fx_ekf_process_noise_t fx_noise;
    fx_ekf_process_noise_from_float(&fx_noise, &NOISE);
    fx_ekf_t fx;
    fx_init_default(&fx, (quat_d){1.0, 0.0, 0.0, 0.0});
    const fx_time_t dt = fx_from_double(1e-3, FX_TIME_FRAC);
    fx_ekf_predict_rate(&fx, &fx_noise, dt);
    const int32_t rate_var_before = fx.cov.m[FX_COV_RATE][FX_COV_RATE];
    const int e_before = fx.cov.e[FX_COV_RATE];
    const bool all[3] = {true, true, true};
    fx_ekf_update_gyro(&fx, (fx_vec3_t){0, 0, 0},
                       fx_scaled_from_double((double)(GYRO_SIGMA * GYRO_SIGMA)), all);
    for (int i = 0; i < 3; i++) {
        assert_int_equal(fx.rate[i], 0);
        assert_int_equal(fx.bias[i], 0);
    }
    assert_int_equal(fx.q.w, 1 << 30);
    /* The rate variance fell from ~1 to ~5e-5: its group moved up by several bits. */
    assert_true(fx.cov.e[FX_COV_RATE] < e_before ||
                fx.cov.m[FX_COV_RATE][FX_COV_RATE] < rate_var_before);
}

static void test_refuses_non_positive_definite(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(7);
    fx_ekf_process_noise_t fx_noise;
    fx_ekf_process_noise_from_float(&fx_noise, &NOISE);
    quat_d q_true = quat_d_normalise((quat_d){0.3, -0.5, 0.7, 0.1});
    fx_ekf_t fx;
    fx_init_default(&fx, q_true);
    ekf_t flt;
    ekf_init(&flt, (quat_t){(float)q_true.w, (float)q_true.x, (float)q_true.y, (float)q_true.z},
             INITIAL_VAR[0], INITIAL_VAR[1], INITIAL_VAR[2]);
    double t = 0.0;
    long refused = 0;
    for (long k = 0; k < 300; k++) {
        sample_t s;
        next_sample(&rng, k, &t, &q_true, &s);
        fx_step(&fx, &fx_noise, &s, fx_scaled_from_double((double)(GYRO_SIGMA * GYRO_SIGMA)),
                fx_scaled_from_double((double)(ATTITUDE_SIGMA * ATTITUDE_SIGMA)), &refused);
    }
    assert_int_equal(refused, 0);
    const int32_t bad[][3][3] = {
        {{1 << 20, 2 << 20, 0}, {2 << 20, 1 << 20, 0}, {0, 0, 1 << 20}},
        {{4 << 20, 2 << 20, 0}, {2 << 20, 1 << 20, 0}, {0, 0, 1 << 20}},
        {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}},
        {{1 << 29, 0, 0}, {0, -(1 << 10), 0}, {0, 0, 1 << 29}},
        {{1 << 29, 1 << 28, 0}, {1 << 28, 1 << 29, 0}, {0, 0, -1}},
    };
    const fx_quat_t attitude =
        to_fx_quat(quat_d_normalise(quat_d_multiply(q_true, (quat_d){1, 1e-3, 0, 0})));
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        fx_ekf_t before = fx;
        assert_false(fx_ekf_update_attitude_information(&fx, attitude, bad[i], -4));
        assert_memory_equal(&before, &fx, sizeof fx);
        /* The float build refuses the same matrices. */
        float info_f[3][3];
        for (int r = 0; r < 3; r++) {
            for (int c = 0; c < 3; c++) {
                info_f[r][c] = (float)ldexp((double)bad[i][r][c], -4);
            }
        }
        ekf_t flt_before = flt;
        assert_false(ekf_update_attitude_information(&flt, (quat_t){1, 0, 0, 0}, info_f));
        assert_memory_equal(&flt_before, &flt, sizeof flt);
    }
    /* The same filter accepts a valid one afterwards. */
    const int32_t good[3][3] = {{1 << 29, 0, 0}, {0, 1 << 29, 0}, {0, 0, 1 << 25}};
    assert_true(fx_ekf_update_attitude_information(&fx, attitude, good, -6));
}

/* The quaternion's range check, which restarts the estimator: a component at a rail, or a
 * norm^2 outside [0.5, 1.5], is out; every unit quaternion and the edges of the band are in. */
static void test_attitude_range(void **state)
{
    (void)state;
    const int32_t one = 1 << 30;
    const int32_t half = 1 << 29;
    const struct {
        fx_quat_t q;
        bool in_range;
    } cases[] = {
        {{one, 0, 0, 0}, true},
        {{0, 0, 0, -one}, true},
        {{half, half, half, half}, true}, /* norm^2 = 1 */
        {{759250125, 0, 0, 0}, true},     /* norm^2 = 0.500000 */
        {{759250124, 0, 0, 0}, false},    /* just below 0.5 */
        {{one, 759250124, 0, 0}, true},   /* just below 1.5 */
        {{one, 759250126, 0, 0}, false},  /* just above 1.5 */
        {{0, 0, 0, 0}, false},
        {{INT32_MAX, 0, 0, 0}, false}, /* a rail: the next step overflows */
        {{0, INT32_MIN, 0, 0}, false},
        {{one, one, 0, 0}, false}, /* norm^2 = 2 */
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        fx_ekf_t ekf;
        memset(&ekf, 0, sizeof ekf);
        ekf.q = cases[i].q;
        assert_int_equal(fx_ekf_attitude_in_range(&ekf), cases[i].in_range);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_attitude_range),
        cmocka_unit_test(test_process_model),
        cmocka_unit_test(test_refuses_non_positive_definite),
        cmocka_unit_test(test_zero_innovation),
        cmocka_unit_test(test_side_by_side),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
