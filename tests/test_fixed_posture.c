/* The fixed-point posture outputs (armpose/fixed/fixed_posture.h) against their float
 * originals (posture.c, arm_kinematics.c, euler_zxz.c) on the same inputs, and against a
 * double twin of the same algorithms written here (the same branch rules, in double), so
 * that each error figure says how far the fixed build is from the float one and from the
 * exact answer. Every comparison prints its measured worst next to the bound it asserts
 * (about 1.5x the measured worst, rounded), so a regression of a few LSB fails.
 *
 * The Euler angles l1 and l3 are ill-conditioned near the singular postures: the error of
 * either build grows like its quaternion error over min(|sin(l2/2)|, |cos(l2/2)|). The float
 * build's quaternion error (~6e-8) then dominates any fixed-float difference, so angle
 * figures are given where that conditioning is at least CONDITIONED, and, everywhere
 * outside the gimbal band, as error times conditioning (rad at unit conditioning). */
#include "test_support.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "armpose/arm_kinematics.h"
#include "armpose/euler_zxz.h"
#include "armpose/fixed/fixed_math.h"
#include "armpose/fixed/fixed_posture.h"
#include "armpose/posture.h"

#define PI 3.14159265358979323846
#define TWO_PI (2.0 * PI)
#define DEG (180.0 / PI)
#define LU 0.30f
#define LF 0.27f
#define CONDITIONED 0.05
#define Q30 1073741824.0

static double angle_of(int32_t raw)
{
    return fx_to_double(raw, FX_POSTURE_ANGLE_FRAC);
}

static fx_quat_t to_fixed(quat_t q)
{
    return (fx_quat_t){
        fx_from_double((double)q.w, FX_UNIT_FRAC), fx_from_double((double)q.x, FX_UNIT_FRAC),
        fx_from_double((double)q.y, FX_UNIT_FRAC), fx_from_double((double)q.z, FX_UNIT_FRAC)};
}

static quat_d from_fixed(fx_quat_t q)
{
    return (quat_d){fx_to_double(q.w, FX_UNIT_FRAC), fx_to_double(q.x, FX_UNIT_FRAC),
                    fx_to_double(q.y, FX_UNIT_FRAC), fx_to_double(q.z, FX_UNIT_FRAC)};
}

static quat_d to_double(quat_t q)
{
    return (quat_d){(double)q.w, (double)q.x, (double)q.y, (double)q.z};
}

static double quat_difference(quat_d a, quat_d b)
{
    return fmax(fmax(fabs(a.w - b.w), fabs(a.x - b.x)), fmax(fabs(a.y - b.y), fabs(a.z - b.z)));
}

/* a - b reduced to [-pi, pi]. */
static double wrapped(double a, double b)
{
    double d = fmod(a - b, TWO_PI);
    if (d > PI) {
        d -= TWO_PI;
    } else if (d < -PI) {
        d += TWO_PI;
    }
    return d;
}

/* min(|sin(l2/2)|, |cos(l2/2)|) of a unit q: what l1 and l3 are divided by. */
static double conditioning(quat_d q)
{
    return fmin(sqrt(q.x * q.x + q.y * q.y), sqrt(q.w * q.w + q.z * q.z));
}

static double uniform_d(test_rng_t *rng, double lo, double hi)
{
    double a = (double)test_uniform(rng, 0.0f, 1.0f);
    double b = (double)test_uniform(rng, 0.0f, 1.0f);
    return lo + (hi - lo) * (a + b / 16777216.0);
}

static int32_t random_int32(test_rng_t *rng)
{
    uint32_t hi = (uint32_t)(test_uniform(rng, 0.0f, 1.0f) * 65536.0f);
    uint32_t lo = (uint32_t)(test_uniform(rng, 0.0f, 1.0f) * 65536.0f);
    return (int32_t)((hi << 16) ^ lo);
}

static void report(const char *what, double worst, double bound, const char *unit)
{
    print_message("%-52s max error %.3g %s (bound %.3g)\n", what, worst, unit, bound);
    assert_true(worst <= bound);
}

/* Angles: in degrees, the unit of the 0.05 deg bar, with radians beside. */
static void report_angle(const char *what, double worst_rad, double bound_rad)
{
    print_message("%-52s max error %.3g deg = %.3g rad (bound %.3g rad)\n", what, worst_rad * DEG,
                  worst_rad, bound_rad);
    assert_true(worst_rad <= bound_rad);
}

/* ---------------------------------------------------------------------------------------
 * euler_zxz.c's zxz_from_quat in double: the same branches, rules and threshold. */

static double nearest_turn_d(double angle, double reference)
{
    double turns = (reference - angle) / TWO_PI;
    if (fabs(turns) < 0.5) {
        return angle;
    }
    return angle + TWO_PI * round(turns);
}

static double distance_d(const double a[3], const double b[3])
{
    double d0 = a[0] - b[0], d1 = a[1] - b[1], d2 = a[2] - b[2];
    return d0 * d0 + d1 * d1 + d2 * d2;
}

/* *margin: how far apart the two branches' squared distances were (infinite when only one
 * was considered), so a test can tell a near tie, where rounding may pick either. */
static bool zxz_d(quat_d q, const double previous[3], double angles[3], double *margin)
{
    double s = sqrt(q.x * q.x + q.y * q.y);
    double c = sqrt(q.w * q.w + q.z * q.z);
    double l1 = previous != NULL ? previous[0] : 0.0;
    double l2 = 2.0 * atan2(s, c);
    double l3;
    bool gimbal = true;
    if (s < (double)ZXZ_GIMBAL_EPSILON) {
        l3 = 2.0 * atan2(q.z, q.w) - l1;
    } else if (c < (double)ZXZ_GIMBAL_EPSILON) {
        l3 = l1 - 2.0 * atan2(q.y, q.x);
    } else {
        double sum = 2.0 * atan2(q.z, q.w);
        double difference = 2.0 * atan2(q.y, q.x);
        l1 = 0.5 * (sum + difference);
        l3 = 0.5 * (sum - difference);
        gimbal = false;
    }
    double reference[3] = {0.0, 0.0, 0.0};
    if (previous != NULL) {
        reference[0] = previous[0];
        reference[1] = previous[1];
        reference[2] = previous[2];
    }
    double best[3] = {nearest_turn_d(l1, reference[0]),
                      previous != NULL ? nearest_turn_d(l2, reference[1]) : l2,
                      nearest_turn_d(l3, reference[2])};
    *margin = HUGE_VAL;
    if (previous != NULL && !gimbal) {
        double flipped[3] = {nearest_turn_d(l1 + PI, reference[0]),
                             nearest_turn_d(-l2, reference[1]),
                             nearest_turn_d(l3 + PI, reference[2])};
        double df = distance_d(flipped, reference), db = distance_d(best, reference);
        *margin = fabs(df - db);
        if (df < db) {
            best[0] = flipped[0];
            best[1] = flipped[1];
            best[2] = flipped[2];
        }
    }
    angles[0] = best[0];
    angles[1] = best[1];
    angles[2] = best[2];
    return gimbal;
}

/* ---------------------------------------------------------------------------------------
 * Elbow: eq 12's sine, w0', Q_e. */

static void check_elbow_sine_geometry(float lu, float lf, uint64_t seed, double *worst_float,
                                      double *worst_double, int *borderline)
{
    fx_arm_geometry_t arm;
    fx_arm_geometry_init(&arm, lu, lf);
    double lu_d = fx_to_double(arm.upper_arm, FX_LENGTH_FRAC);
    double lf_d = fx_to_double(arm.forearm, FX_LENGTH_FRAC);
    test_rng_t rng = test_rng_seeded(seed);
    for (int n = 0; n < 200000; n++) {
        /* Radii from the shoulder out past full extension: in and out of reach, and a band
         * of +-1e-4 m around both limits. */
        double reach = (double)(lu + lf), fold = fabs((double)(lu - lf));
        double radius;
        switch (n % 4) {
            case 0:
                radius = uniform_d(&rng, 0.0, 1.3 * reach);
                break;
            case 1:
                radius = reach + uniform_d(&rng, -1e-4, 1e-4);
                break;
            case 2:
                radius = fold + uniform_d(&rng, -1e-4, 1e-4);
                break;
            default:
                radius = uniform_d(&rng, fold, reach);
                break;
        }
        vec3_t wrist = vec3_scale(test_random_unit_vec3(&rng), (float)radius);
        bool float_out;
        float expected = arm_elbow_sine(wrist, lu, lf, &float_out);
        fx_vec3_t w = {fx_from_double((double)wrist.x, FX_LENGTH_FRAC),
                       fx_from_double((double)wrist.y, FX_LENGTH_FRAC),
                       fx_from_double((double)wrist.z, FX_LENGTH_FRAC)};
        bool out;
        fx_unit_t sine = fx_arm_elbow_sine(&arm, w, &out);
        double x = fx_to_double(w.x, FX_LENGTH_FRAC), y = fx_to_double(w.y, FX_LENGTH_FRAC);
        double z = fx_to_double(w.z, FX_LENGTH_FRAC);
        double exact = (x * x + y * y + z * z - lu_d * lu_d - lf_d * lf_d) / (2.0 * lu_d * lf_d);
        bool exact_out = fabs(exact) > 1.0;
        double clipped = fmax(-1.0, fmin(1.0, exact));
        double got = fx_to_double(sine, FX_UNIT_FRAC);
        /* Clipping gives exactly +-1, flagged exactly when the exact sine is beyond. */
        if (out) {
            assert_true(sine == FX_ONE_UNIT || sine == -FX_ONE_UNIT);
        }
        if (fabs(fabs(exact) - 1.0) > 1e-12) {
            assert_true(out == exact_out);
        }
        if (float_out != out) {
            /* Only where the float build's own rounding decides. */
            assert_true(fabs(fabs((double)expected) - 1.0) < 1e-6 ||
                        fabs(fabs(exact) - 1.0) < 1e-6);
            (*borderline)++;
        }
        *worst_double = fmax(*worst_double, fabs(got - clipped));
        *worst_float = fmax(*worst_float, fabs(got - (double)expected));
    }
}

static void test_elbow_sine(void **state)
{
    (void)state;
    double worst_float = 0.0, worst_double = 0.0;
    int borderline = 0;
    check_elbow_sine_geometry(LU, LF, 301, &worst_float, &worst_double, &borderline);
    check_elbow_sine_geometry(0.35f, 0.25f, 302, &worst_float, &worst_double, &borderline);
    check_elbow_sine_geometry(0.05f, 0.04f, 303, &worst_float, &worst_double, &borderline);
    check_elbow_sine_geometry(1.6f, 1.9f, 304, &worst_float, &worst_double, &borderline);
    print_message("elbow sine: %d of 800000 wrists within float rounding of +-1 flagged "
                  "differently by the float build\n",
                  borderline);
    report("elbow sine vs double (4 geometries)", worst_double * Q30, 1.5, "LSB");
    report("elbow sine vs float", worst_float, 7e-7, "");

    /* Exactly at the limits of the stored lengths: +-1 without the flag; one LSB further,
     * +-1 with it. */
    fx_arm_geometry_t arm;
    fx_arm_geometry_init(&arm, LU, LF);
    int32_t reach = arm.upper_arm + arm.forearm, fold = arm.upper_arm - arm.forearm;
    bool out = true;
    assert_int_equal(fx_arm_elbow_sine(&arm, (fx_vec3_t){reach, 0, 0}, &out), FX_ONE_UNIT);
    assert_false(out);
    assert_int_equal(fx_arm_elbow_sine(&arm, (fx_vec3_t){0, -(reach + 1), 0}, &out), FX_ONE_UNIT);
    assert_true(out);
    assert_int_equal(fx_arm_elbow_sine(&arm, (fx_vec3_t){0, 0, -fold}, &out), -FX_ONE_UNIT);
    assert_false(out);
    assert_int_equal(fx_arm_elbow_sine(&arm, (fx_vec3_t){fold - 1, 0, 0}, &out), -FX_ONE_UNIT);
    assert_true(out);
    /* One LSB inside: unflagged, 1 - 2 (lu + lf) 2^-27 / (2 lu lf) (56 LSB below 1 here)
     * and -1 + 2 (lu - lf) 2^-27 / (2 lu lf), to the rounding. */
    double lu = fx_to_double(arm.upper_arm, FX_LENGTH_FRAC),
           lf = fx_to_double(arm.forearm, FX_LENGTH_FRAC);
    double lsb = ldexp(1.0, -FX_LENGTH_FRAC);
    fx_unit_t s = fx_arm_elbow_sine(&arm, (fx_vec3_t){reach - 1, 0, 0}, &out);
    assert_false(out);
    assert_true(fabs(fx_to_double(s, FX_UNIT_FRAC) -
                     (1.0 - (2.0 * (lu + lf) - lsb) * lsb / (2.0 * lu * lf))) *
                    Q30 <
                1.0);
    s = fx_arm_elbow_sine(&arm, (fx_vec3_t){0, fold + 1, 0}, &out);
    assert_false(out);
    assert_true(fabs(fx_to_double(s, FX_UNIT_FRAC) -
                     (-1.0 + (2.0 * (lu - lf) + lsb) * lsb / (2.0 * lu * lf))) *
                    Q30 <
                1.0);
    /* The shoulder itself, and the largest wrists the format holds (|w|^2 near 3 2^62). */
    assert_int_equal(fx_arm_elbow_sine(&arm, (fx_vec3_t){0, 0, 0}, &out), -FX_ONE_UNIT);
    assert_true(out);
    assert_int_equal(fx_arm_elbow_sine(&arm, (fx_vec3_t){INT32_MIN, INT32_MIN, INT32_MIN}, &out),
                     FX_ONE_UNIT);
    assert_true(out);
    assert_int_equal(fx_arm_elbow_sine(&arm, (fx_vec3_t){INT32_MAX, 0, INT32_MIN}, &out),
                     FX_ONE_UNIT);
    assert_true(out);
    /* Half way between the limits, sin = 0 exactly: |w|^2 = lu^2 + lf^2. */
    double middle = sqrt((double)LU * (double)LU + (double)LF * (double)LF);
    s = fx_arm_elbow_sine(&arm, (fx_vec3_t){fx_from_double(middle, FX_LENGTH_FRAC), 0, 0}, &out);
    assert_false(out);
    assert_true(abs(s) < 64); /* the wrist's own quantisation, 7.5e-9 m / (lu lf) */
}

/* The sines the elbow functions take: a sweep of [-1, 1], random points, and the ends. */
static float elbow_sine_sample(test_rng_t *rng, int n, int count)
{
    if (n == 0) {
        return 1.0f;
    }
    if (n == 1) {
        return -1.0f;
    }
    if (n == 2) {
        return 0.0f;
    }
    if (n < count / 2) {
        return -1.0f + 2.0f * (float)n / (float)(count / 2);
    }
    if (n < 3 * count / 4) {
        /* Within 1e-4 of +-1, where the cosine is steepest. */
        float t = test_uniform(rng, 0.0f, 1e-4f);
        return n % 2 != 0 ? 1.0f - t : -1.0f + t;
    }
    return test_uniform(rng, -1.0f, 1.0f);
}

static void test_wrist_in_upper_arm(void **state)
{
    (void)state;
    fx_arm_geometry_t arm;
    fx_arm_geometry_init(&arm, LU, LF);
    double lu = fx_to_double(arm.upper_arm, FX_LENGTH_FRAC),
           lf = fx_to_double(arm.forearm, FX_LENGTH_FRAC);
    test_rng_t rng = test_rng_seeded(311);
    double worst_float = 0.0, worst_double = 0.0;
    const int count = 200000;
    for (int n = 0; n < count; n++) {
        float sine = elbow_sine_sample(&rng, n, count);
        fx_unit_t s = fx_from_double((double)sine, FX_UNIT_FRAC);
        double sd = fx_to_double(s, FX_UNIT_FRAC);
        fx_vec3_t w = fx_arm_wrist_in_upper_arm(&arm, s);
        vec3_t expected = arm_wrist_in_upper_arm(sine, LU, LF);
        double exact[3] = {lf * sqrt((1.0 - sd) * (1.0 + sd)), 0.0, -lu - lf * sd};
        double got[3] = {fx_to_double(w.x, FX_LENGTH_FRAC), fx_to_double(w.y, FX_LENGTH_FRAC),
                         fx_to_double(w.z, FX_LENGTH_FRAC)};
        double from_float[3] = {(double)expected.x, (double)expected.y, (double)expected.z};
        for (int i = 0; i < 3; i++) {
            worst_double = fmax(worst_double, fabs(got[i] - exact[i]));
            worst_float = fmax(worst_float, fabs(got[i] - from_float[i]));
        }
    }
    report("w0' vs double", worst_double, 6e-9, "m");
    report("w0' vs float", worst_float, 3e-7, "m");
}

static void test_elbow_quat(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(321);
    double worst_float = 0.0, worst_double = 0.0, worst_norm = 0.0;
    const int count = 200000;
    for (int n = 0; n < count; n++) {
        float sine = elbow_sine_sample(&rng, n, count);
        fx_unit_t s = fx_from_double((double)sine, FX_UNIT_FRAC);
        double t = asin(fx_to_double(s, FX_UNIT_FRAC));
        quat_d got = from_fixed(fx_arm_elbow_quat_from_sine(s));
        quat_d exact = {cos(0.5 * t), 0.0, sin(0.5 * t), 0.0};
        quat_d from_float = to_double(arm_elbow_quat_from_sine(sine));
        assert_true(got.x == 0.0 && got.z == 0.0);
        worst_double = fmax(worst_double, quat_difference(got, exact));
        worst_float = fmax(worst_float, quat_difference(got, from_float));
        worst_norm = fmax(worst_norm, fabs(sqrt(got.w * got.w + got.y * got.y) - 1.0));
    }
    report("Q_e vs double (per component)", worst_double * Q30, 2.8, "LSB");
    report("Q_e vs float (per component)", worst_float, 4e-7, "");
    report("Q_e |norm - 1|", worst_norm * Q30, 2.8, "LSB");
    /* The ends exactly: s = 0 is the identity, s = +-1 the 45 degree half angles. */
    fx_quat_t identity = fx_arm_elbow_quat_from_sine(0);
    assert_int_equal(identity.w, FX_ONE_UNIT);
    assert_int_equal(identity.y, 0);
    fx_quat_t extended = fx_arm_elbow_quat_from_sine(FX_ONE_UNIT);
    assert_true(abs(extended.w - 759250125) <= 1 && abs(extended.y - 759250125) <= 1);
    /* Beyond +-1 it clamps, as fx_asin does. */
    fx_quat_t clamped = fx_arm_elbow_quat_from_sine(-FX_ONE_UNIT - 1000);
    fx_quat_t end = fx_arm_elbow_quat_from_sine(-FX_ONE_UNIT);
    assert_true(clamped.w == end.w && clamped.y == end.y);
}

/* ---------------------------------------------------------------------------------------
 * The arctangent inside T^-1, measured through T^-1 itself: q = [w 0 0 z] is gimbal lock at
 * l2 = 0 with l3 = 2 atan2(z, w), q = [0 x y 0] at l2 = pi with l3 = -2 atan2(y, x), any
 * int32 components (the function's contract is that only the ratio counts). */

static void test_arctangent_whole_range(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(331);
    double worst = 0.0, worst_cordic = 0.0;
    for (int n = 0; n < 600000; n++) {
        int32_t a, b;
        switch (n % 4) {
            case 0:
                a = random_int32(&rng);
                b = random_int32(&rng);
                break;
            case 1: {
                /* Directions at radii 2^3 .. 2^31. */
                double angle = uniform_d(&rng, -PI, PI);
                double radius = ldexp(1.0, 3 + n % 28) * uniform_d(&rng, 1.0, 1.999);
                a = (int32_t)(radius * sin(angle));
                b = (int32_t)(radius * cos(angle));
                break;
            }
            case 2: {
                /* Near the axes and the diagonals, and across the cut at pi. */
                int32_t big = random_int32(&rng) | 0x40000000;
                int32_t small = (int32_t)(test_uniform(&rng, -64.0f, 64.0f));
                int pick = (n / 4) % 4;
                a = pick == 0 ? small : (pick == 1 ? big : big + small);
                b = pick == 0 ? -abs(big) : (pick == 1 ? small : big);
                break;
            }
            default:
                a = random_int32(&rng) >> (n % 31);
                b = random_int32(&rng) >> ((n / 31) % 31);
                break;
        }
        double exact = (a == 0 && b == 0) ? 0.0 : atan2((double)a, (double)b);
        int32_t angles[3];
        double got;
        /* [0 x y 0] is at l2 = pi only while x^2 + y^2 is above the band: otherwise the
         * test on |sin(l2/2)| comes first, as in the float build. */
        if (n % 2 == 0 || (abs(a) < (1 << 20) && abs(b) < (1 << 20))) {
            assert_true(fx_zxz_from_quat((fx_quat_t){b, 0, 0, a}, NULL, angles));
            got = 0.5 * angle_of(angles[2]);
        } else {
            assert_true(fx_zxz_from_quat((fx_quat_t){0, b, a, 0}, NULL, angles));
            got = -0.5 * angle_of(angles[2]);
        }
        assert_int_equal(angles[0], 0);
        /* 2 atan2 is defined modulo 2 pi; the angle modulo pi. */
        double e = fabs(wrapped(2.0 * got, 2.0 * exact)) / 2.0;
        worst = fmax(worst, e);
        worst_cordic =
            fmax(worst_cordic, fabs(wrapped(fx_to_double(fx_atan2(a, b), FX_ANGLE_FRAC), exact)));
    }
    print_message("(fx_atan2, the CORDIC, on the same inputs: %.3g rad)\n", worst_cordic);
    /* Includes the Q5.26 output's rounding, 0.5 LSB = 7.5e-9 rad of 2 atan2. */
    report_angle("atan2 in T^-1 vs double", worst, 1e-8);
}

/* ---------------------------------------------------------------------------------------
 * T^-1. */

static void test_zxz_default_branch(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(341);
    double worst_float[3] = {0}, worst_double[3] = {0}, worst_scaled = 0.0;
    for (int n = 0; n < 200000; n++) {
        quat_t q = test_random_quat(&rng);
        if (n % 8 == 0) {
            q = (quat_t){-q.w, -q.x, -q.y, -q.z};
        }
        fx_quat_t fq = to_fixed(q);
        quat_d qd = from_fixed(fq);
        int32_t got[3];
        float expected[3];
        double exact[3], margin;
        bool gimbal = fx_zxz_from_quat(fq, NULL, got);
        assert_true(gimbal == zxz_from_quat(q, NULL, expected));
        assert_true(gimbal == zxz_d(qd, NULL, exact, &margin));
        /* The default branch: l2 in [0, pi], l1 and l3 in (-pi, pi]. */
        assert_true(got[1] >= 0 && angle_of(got[1]) <= PI + 1e-8);
        assert_true(fabs(angle_of(got[0])) <= PI + 1e-8 && fabs(angle_of(got[2])) <= PI + 1e-8);
        double cond = conditioning(qd);
        for (int i = 0; i < 3; i++) {
            /* +-pi may come out as either end: modulo 2 pi. */
            double ef = fabs(wrapped(angle_of(got[i]), (double)expected[i]));
            double ed = fabs(wrapped(angle_of(got[i]), exact[i]));
            if (i == 1 || cond >= CONDITIONED) {
                worst_float[i] = fmax(worst_float[i], ef);
                worst_double[i] = fmax(worst_double[i], ed);
            }
            if (i != 1) {
                worst_scaled = fmax(worst_scaled, ed * cond);
            }
        }
    }
    report_angle("T^-1 default: l1 vs float", worst_float[0], 1e-6);
    report_angle("T^-1 default: l2 vs float", worst_float[1], 5.5e-7);
    report_angle("T^-1 default: l3 vs float", worst_float[2], 1e-6);
    report_angle("T^-1 default: l1 vs double", worst_double[0], 2e-8);
    report_angle("T^-1 default: l2 vs double", worst_double[1], 1.5e-8);
    report_angle("T^-1 default: l3 vs double", worst_double[2], 2e-8);
    report("T^-1 default: l1, l3 vs double x conditioning", worst_scaled, 1.4e-8, "rad");
}

typedef struct {
    double worst_float[3];
    double worst_double[3];
    double worst_float_scaled;
    double worst_double_scaled;
    double float_double[3];
    int steps;
    int near_ties;
    int gimbal_steps;
    int crossings_zero;
    int crossings_pi;
} track_stats_t;

/* One step of a trajectory in angle space through T and back, in the three builds, each
 * with its own history. The branch must be the float build's: every angle within
 * branch_tolerance of it (a wrong branch is pi off in l1, l3 or 2 l2 in l2). */
static void track_step(const float truth[3], float previous_f[3], int32_t previous_x[3],
                       double previous_d[3], track_stats_t *st, double branch_tolerance)
{
    quat_t q = zxz_to_quat(truth);
    fx_quat_t fq = to_fixed(q);
    quat_d qd = to_double(q);
    float out_f[3];
    int32_t out_x[3];
    double out_d[3], margin;
    bool gimbal_f = zxz_from_quat(q, previous_f, out_f);
    bool gimbal_x = fx_zxz_from_quat(fq, previous_x, out_x);
    bool gimbal_d = zxz_d(qd, previous_d, out_d, &margin);
    if (!(gimbal_x == gimbal_f && gimbal_x == gimbal_d)) {
        print_error("gimbal lock: fixed %d, float %d, double %d at [%.9g %.9g %.9g], |sin(l2/2)| "
                    "%.9g, |cos(l2/2)| %.9g\n",
                    gimbal_x, gimbal_f, gimbal_d, (double)truth[0], (double)truth[1],
                    (double)truth[2], sqrt(qd.x * qd.x + qd.y * qd.y),
                    sqrt(qd.w * qd.w + qd.z * qd.z));
        fail();
    }
    st->steps++;
    st->gimbal_steps += gimbal_x ? 1 : 0;
    /* Squared distances this close could go either way under rounding. */
    if (margin < 1e-4) {
        st->near_ties++;
    }
    double cond = conditioning(qd);
    for (int i = 0; i < 3; i++) {
        /* Modulo 2 pi: the walks drift past FX_POSTURE_ANGLE_LIMIT, where the fixed angles
         * are brought back by turns (test_turns_and_limit checks them unwrapped). A wrong
         * branch is still pi off in l1 and l3. */
        assert_true(abs(out_x[i]) <= FX_POSTURE_ANGLE_LIMIT);
        double ef = fabs(wrapped(angle_of(out_x[i]), (double)out_f[i]));
        double ed = fabs(wrapped(angle_of(out_x[i]), out_d[i]));
        if (!(ef <= branch_tolerance)) {
            print_error("angle %d: fixed %.9g, float %.9g, double %.9g (truth %.7g %.7g %.7g, "
                        "branch margin %.3g, conditioning %.3g)\n",
                        i + 1, angle_of(out_x[i]), (double)out_f[i], out_d[i], (double)truth[0],
                        (double)truth[1], (double)truth[2], margin, cond);
            fail();
        }
        if (i == 1 || cond >= CONDITIONED) {
            st->worst_float[i] = fmax(st->worst_float[i], ef);
            st->worst_double[i] = fmax(st->worst_double[i], ed);
            st->float_double[i] =
                fmax(st->float_double[i], fabs(wrapped((double)out_f[i], out_d[i])));
        }
        if (i != 1 && !gimbal_x) {
            st->worst_float_scaled = fmax(st->worst_float_scaled, ef * cond);
            st->worst_double_scaled = fmax(st->worst_double_scaled, ed * cond);
        }
        previous_f[i] = out_f[i];
        previous_x[i] = out_x[i];
        previous_d[i] = out_d[i];
    }
}

static void start_track(const float truth[3], float previous_f[3], int32_t previous_x[3],
                        double previous_d[3])
{
    for (int i = 0; i < 3; i++) {
        previous_f[i] = truth[i];
        previous_x[i] = fx_from_double((double)truth[i], FX_POSTURE_ANGLE_FRAC);
        previous_d[i] = (double)truth[i];
    }
}

static void test_zxz_continuous_trajectories(void **state)
{
    (void)state;
    track_stats_t st = {{0}, {0}, 0, 0, {0}, 0, 0, 0, 0, 0};
    float pf[3];
    int32_t px[3];
    double pd[3];
    /* Damped random walks in angle space crossing l2 = 0 and l2 = pi many times, with
     * steps up to ~0.1 rad: different seeds, speeds and starts. */
    for (int walk = 0; walk < 12; walk++) {
        test_rng_t rng = test_rng_seeded(351 + (uint64_t)walk);
        float truth[3] = {test_uniform(&rng, -3.0f, 3.0f), test_uniform(&rng, -0.3f, 0.3f),
                          test_uniform(&rng, -3.0f, 3.0f)};
        float velocity[3] = {0.0f, 0.0f, 0.0f};
        float kick = walk < 4 ? 1e-3f : (walk < 8 ? 3e-3f : 1e-4f);
        start_track(truth, pf, px, pd);
        for (int k = 0; k < 25000; k++) {
            float old_l2 = truth[1];
            for (int i = 0; i < 3; i++) {
                velocity[i] = 0.99f * velocity[i] + test_uniform(&rng, -kick, kick);
                truth[i] += velocity[i];
            }
            double floor_old = floor((double)old_l2 / PI), floor_new = floor((double)truth[1] / PI);
            if (floor_old != floor_new) {
                long m = labs((long)fmax(floor_old, floor_new));
                if (m % 2 == 0) {
                    st.crossings_zero++;
                } else {
                    st.crossings_pi++;
                }
            }
            track_step(truth, pf, px, pd, &st, 0.05);
        }
    }
    /* Straight through l2 = 0, l2 = pi and the gimbal band, with l1, l3 fixed and moving. */
    for (int pass = 0; pass < 6; pass++) {
        float step = pass % 2 == 0 ? 2e-3f : 2e-5f;
        float centre = pass < 2 ? 0.0f : (pass < 4 ? (float)PI : (float)(-PI));
        float truth[3] = {0.8f, centre + 150.0f * step, -0.5f};
        start_track(truth, pf, px, pd);
        for (int k = 0; k <= 300; k++) {
            truth[0] = 0.8f + 1e-3f * (float)k * (float)(pass % 3);
            /* A third of a step off the grid: step 10 of the fine passes would otherwise
             * sit on the band's edge, where only the float build's rounding decides. */
            truth[1] = centre + ((float)(150 - k) + (pass % 2 == 0 ? 0.0f : 0.33f)) * step;
            truth[2] = -0.5f - 2e-3f * (float)k;
            track_step(truth, pf, px, pd, &st, 0.05);
        }
    }
    print_message("T^-1 tracks: %d steps, %d crossings of l2 = 0, %d of l2 = pi, %d in gimbal "
                  "lock, %d near ties of the branch distances\n",
                  st.steps, st.crossings_zero, st.crossings_pi, st.gimbal_steps, st.near_ties);
    assert_true(st.crossings_zero >= 50 && st.crossings_pi >= 50 && st.gimbal_steps >= 50);
    print_message("(float build vs double on the same tracks: l1 %.3g, l2 %.3g, l3 %.3g rad)\n",
                  st.float_double[0], st.float_double[1], st.float_double[2]);
    report_angle("T^-1 tracks: l1 vs float", st.worst_float[0], 7e-6);
    report_angle("T^-1 tracks: l2 vs float", st.worst_float[1], 6e-6);
    report_angle("T^-1 tracks: l3 vs float", st.worst_float[2], 7e-6);
    report_angle("T^-1 tracks: l1 vs double", st.worst_double[0], 4.5e-8);
    report_angle("T^-1 tracks: l2 vs double", st.worst_double[1], 4e-8);
    report_angle("T^-1 tracks: l3 vs double", st.worst_double[2], 4.5e-8);
    report("T^-1 tracks: l1, l3 vs float x conditioning", st.worst_float_scaled, 5e-6, "rad");
    report("T^-1 tracks: l1, l3 vs double x conditioning", st.worst_double_scaled, 2.6e-8, "rad");
}

static void test_zxz_gimbal_rules(void **state)
{
    (void)state;
    /* euler_zxz.c's cases in fixed point: at l2 = 0 l1 is held exactly, l3 = sum - l1. */
    float l[3] = {0.7f, 0.0f, -0.4f};
    fx_quat_t q = to_fixed(zxz_to_quat(l));
    int32_t previous[3] = {fx_from_double(1.2, 26), fx_from_double(0.1, 26),
                           fx_from_double(0.5, 26)};
    int32_t out[3];
    assert_true(fx_zxz_from_quat(q, previous, out));
    assert_int_equal(out[0], previous[0]);
    assert_true(fabs(angle_of(out[1])) < 1e-6);
    assert_true(fabs(angle_of(out[2]) - (0.3 - 1.2)) < 1e-6);
    /* Without history l1 = 0. */
    assert_true(fx_zxz_from_quat(q, NULL, out));
    assert_int_equal(out[0], 0);
    assert_true(fabs(angle_of(out[2]) - 0.3) < 1e-6);
    /* At l2 = pi only l1 - l3 = 1.1 is defined; l3 on the turn nearest previous[2]. */
    float m[3] = {0.7f, (float)PI, -0.4f};
    q = to_fixed(zxz_to_quat(m));
    int32_t previous_pi[3] = {fx_from_double(-2.0, 26), fx_from_double(3.0, 26),
                              fx_from_double(-3.0, 26)};
    assert_true(fx_zxz_from_quat(q, previous_pi, out));
    assert_int_equal(out[0], previous_pi[0]);
    assert_true(fabs(angle_of(out[1]) - PI) < 1e-6);
    assert_true(fabs(angle_of(out[2]) - (-2.0 - 1.1)) < 2e-6);
    /* The threshold on |sin(l2/2)|: inside and outside by a factor 2, as the float test. */
    const float inside = 2.0f * 0.5f * ZXZ_GIMBAL_EPSILON,
                outside = 2.0f * 2.0f * ZXZ_GIMBAL_EPSILON;
    float a[3] = {0.3f, inside, 0.2f}, b[3] = {0.3f, outside, 0.2f};
    float c[3] = {0.3f, (float)PI - inside, 0.2f}, d[3] = {0.3f, (float)PI - outside, 0.2f};
    assert_true(fx_zxz_from_quat(to_fixed(zxz_to_quat(a)), NULL, out));
    assert_false(fx_zxz_from_quat(to_fixed(zxz_to_quat(b)), NULL, out));
    assert_true(fx_zxz_from_quat(to_fixed(zxz_to_quat(c)), NULL, out));
    assert_false(fx_zxz_from_quat(to_fixed(zxz_to_quat(d)), NULL, out));
    /* The true branch when the history says so: l2 < 0 comes out as it went in. */
    float n[3] = {0.4f, -1.0f, 2.0f};
    int32_t history[3] = {fx_from_double(0.4, 26), fx_from_double(-1.0, 26),
                          fx_from_double(2.0, 26)};
    assert_false(fx_zxz_from_quat(to_fixed(zxz_to_quat(n)), history, out));
    assert_true(fabs(angle_of(out[0]) - 0.4) < 1e-6 && fabs(angle_of(out[1]) + 1.0) < 1e-6 &&
                fabs(angle_of(out[2]) - 2.0) < 1e-6);
    /* previous may be angles itself. */
    assert_false(fx_zxz_from_quat(to_fixed(zxz_to_quat(n)), history, history));
    assert_int_equal(history[0], out[0]);
    assert_int_equal(history[1], out[1]);
    assert_int_equal(history[2], out[2]);
}

/* Several turns of l1 and l3 (and of l2, tumbling through 0 and pi), past the limit:
 * continuous and equal to the float build's angles until it passes +-FX_POSTURE_ANGLE_LIMIT,
 * then brought back by whole turns and equal to them modulo 2 pi. */
static void test_turns_and_limit(void **state)
{
    (void)state;
    const double limit = angle_of(FX_POSTURE_ANGLE_LIMIT);
    assert_true(fabs(limit - 8.0 * PI) < 1e-7);
    /* One more turn still fits Q5.26's 32 rad. */
    assert_true(limit + TWO_PI < 32.0);
    enum {
        STEPS = 6000
    };
    int wraps[3] = {0, 0, 0};
    double worst_same = 0.0, worst_modulo = 0.0;
    for (int pattern = 0; pattern < 3; pattern++) {
        float pf[3];
        int32_t px[3];
        float truth[3] = {2.5f, 1.0f, -2.5f};
        for (int i = 0; i < 3; i++) {
            pf[i] = truth[i];
            px[i] = fx_from_double((double)truth[i], 26);
        }
        for (int k = 1; k <= STEPS; k++) {
            /* 6 turns of l1 and -6 of l3; in pattern 1 l2 turns 5 times too; pattern 2 goes
             * the other way. */
            double t = (double)k / STEPS;
            double sign = pattern == 2 ? -1.0 : 1.0;
            truth[0] = (float)(2.5 + sign * 6.0 * TWO_PI * t);
            truth[1] = pattern == 1 ? (float)(1.0 + 5.0 * TWO_PI * t) : 1.0f;
            truth[2] = (float)(-2.5 - sign * 6.0 * TWO_PI * t);
            quat_t q = zxz_to_quat(truth);
            float out_f[3];
            int32_t out_x[3];
            zxz_from_quat(q, pf, out_f);
            fx_zxz_from_quat(to_fixed(q), px, out_x);
            for (int i = 0; i < 3; i++) {
                double got = angle_of(out_x[i]), step = got - angle_of(px[i]);
                assert_true(fabs(got) <= limit);
                /* Continuous, or a whole turn when it was brought back. */
                if (fabs(step) > 0.1) {
                    assert_true(fabs(fabs(step) - TWO_PI) < 0.1);
                    wraps[i]++;
                }
                if (fabs((double)out_f[i]) < limit - 0.1) {
                    worst_same = fmax(worst_same, fabs(got - (double)out_f[i]));
                }
                worst_modulo = fmax(worst_modulo, fabs(wrapped(got, (double)out_f[i])));
                pf[i] = out_f[i];
                px[i] = out_x[i];
            }
        }
        /* The float build kept going: 6 turns from 2.5 rad. */
        assert_true(fabs((double)pf[0] - (2.5 + (pattern == 2 ? -1.0 : 1.0) * 12.0 * PI)) < 1e-3);
    }
    print_message("turns: l1, l2, l3 brought back %d, %d, %d times\n", wraps[0], wraps[1],
                  wraps[2]);
    assert_true(wraps[0] >= 3 && wraps[1] >= 1 && wraps[2] >= 3);
    /* The float angles reach 40 rad, where its ulp is 3.8e-6 and its accumulated
     * nearest_turn shifts carry as much. */
    report_angle("turns: vs float, below the limit", worst_same, 3e-6);
    report_angle("turns: vs float modulo 2 pi", worst_modulo, 6e-6);

    /* Any history, even beyond the limit or at the ends of int32, gives angles within the
     * limit, the right ones modulo 2 pi. */
    test_rng_t rng = test_rng_seeded(361);
    for (int n = 0; n < 20000; n++) {
        quat_t q = test_random_quat(&rng);
        int32_t previous[3], out[3];
        for (int i = 0; i < 3; i++) {
            previous[i] = n < 4 ? (n % 2 == 0 ? INT32_MAX : INT32_MIN) : random_int32(&rng);
        }
        float fprev[3] = {(float)angle_of(previous[0]), (float)angle_of(previous[1]),
                          (float)angle_of(previous[2])};
        float expected[3];
        bool gimbal = fx_zxz_from_quat(to_fixed(q), previous, out);
        assert_true(gimbal == zxz_from_quat(q, fprev, expected));
        for (int i = 0; i < 3; i++) {
            assert_true(abs(out[i]) <= FX_POSTURE_ANGLE_LIMIT);
        }
        /* Same rotation: the angles modulo 2 pi per angle (a turn of l1 or l3 alone negates
         * the quaternion). */
        quat_d got = to_double(zxz_to_quat(
            (float[3]){(float)angle_of(out[0]), (float)angle_of(out[1]), (float)angle_of(out[2])}));
        quat_d qd = to_double(q);
        double sign = got.w * qd.w + got.x * qd.x + got.y * qd.y + got.z * qd.z < 0.0 ? -1.0 : 1.0;
        quat_d signed_got = {sign * got.w, sign * got.x, sign * got.y, sign * got.z};
        assert_true(quat_difference(signed_got, qd) < 1e-5);
    }
}

/* ---------------------------------------------------------------------------------------
 * The whole posture. */

typedef struct {
    quat_d qs, qe, qw;
    double theta[7];
} posture_d_t;

/* posture.c in double. */
static void posture_d(posture_d_t *p, quat_d qs, double sine, quat_d hand,
                      const posture_d_t *previous, double *margin)
{
    double cosine = sqrt((1.0 - sine) * (1.0 + sine));
    double half_cosine = sqrt(0.5 * (1.0 + cosine));
    quat_d qe = {half_cosine, 0.0, 0.5 * sine / half_cosine, 0.0};
    quat_d a = quat_d_multiply(qs, qe);
    quat_d qw = quat_d_multiply((quat_d){a.w, -a.x, -a.y, -a.z}, hand);
    if (previous != NULL && qw.w * previous->qw.w + qw.x * previous->qw.x + qw.y * previous->qw.y +
                                    qw.z * previous->qw.z <
                                0.0) {
        qw = (quat_d){-qw.w, -qw.x, -qw.y, -qw.z};
    }
    double m1, m2;
    double shoulder[3], wrist[3];
    zxz_d(qs, previous != NULL ? &previous->theta[0] : NULL, shoulder, &m1);
    zxz_d(qw, previous != NULL ? &previous->theta[4] : NULL, wrist, &m2);
    for (int i = 0; i < 3; i++) {
        p->theta[i] = shoulder[i];
        p->theta[4 + i] = wrist[i];
    }
    p->theta[3] = asin(sine);
    p->qs = qs;
    p->qe = qe;
    p->qw = qw;
    *margin = fmin(m1, m2);
}

static void random_joints(test_rng_t *rng, float theta[7])
{
    theta[0] = test_uniform(rng, -(float)PI, (float)PI);
    theta[1] = test_uniform(rng, 0.0f, (float)PI);
    theta[2] = test_uniform(rng, -(float)PI, (float)PI);
    theta[3] = test_uniform(rng, -1.0f, 1.5f);
    theta[4] = test_uniform(rng, -(float)PI, (float)PI);
    theta[5] = test_uniform(rng, -1.5f, 1.5f);
    theta[6] = test_uniform(rng, -(float)PI, (float)PI);
}

typedef struct {
    double worst_float[7];
    double worst_double[7];
    double float_double[7];
    double worst_qw_float, worst_qw_double, worst_qe_float;
    int flag_borderline;
    int near_ties;
    int samples;
} posture_stats_t;

static void compare_posture(const fx_posture_t *x, const posture_t *f, const posture_d_t *d,
                            double gimbal_sine, posture_stats_t *st, double branch_tolerance)
{
    st->samples++;
    double cond_shoulder = conditioning(d->qs), cond_wrist = conditioning(d->qw);
    for (int j = 0; j < 7; j++) {
        /* Modulo 2 pi, as in track_step. */
        double got = angle_of(x->theta[j]);
        assert_true(abs(x->theta[j]) <= FX_POSTURE_ANGLE_LIMIT);
        double ef = fabs(wrapped(got, (double)f->theta_rad[j])),
               ed = fabs(wrapped(got, d->theta[j]));
        if (!(ef <= branch_tolerance)) {
            print_error("theta%d: fixed %.9g, float %.9g, double %.9g (conditioning %.3g, %.3g)\n",
                        j + 1, got, (double)f->theta_rad[j], d->theta[j], cond_shoulder,
                        cond_wrist);
            fail();
        }
        bool ill = (j == 0 || j == 2) ? cond_shoulder < CONDITIONED
                                      : ((j == 4 || j == 6) ? cond_wrist < CONDITIONED : false);
        if (!ill) {
            st->worst_float[j] = fmax(st->worst_float[j], ef);
            st->worst_double[j] = fmax(st->worst_double[j], ed);
            st->float_double[j] =
                fmax(st->float_double[j], fabs(wrapped((double)f->theta_rad[j], d->theta[j])));
        }
    }
    st->worst_qw_float =
        fmax(st->worst_qw_float, quat_difference(from_fixed(x->qw), to_double(f->qw)));
    st->worst_qw_double = fmax(st->worst_qw_double, quat_difference(from_fixed(x->qw), d->qw));
    st->worst_qe_float =
        fmax(st->worst_qe_float, quat_difference(from_fixed(x->qe), to_double(f->qe)));
    /* The flags: the float build's, except within its rounding of the threshold. */
    quat_d qs = d->qs, qw = d->qw;
    double ms = 2.0 * sqrt((qs.x * qs.x + qs.y * qs.y) * (qs.w * qs.w + qs.z * qs.z));
    double mw = 2.0 * sqrt((qw.x * qw.x + qw.y * qw.y) * (qw.w * qw.w + qw.z * qw.z));
    if (fabs(ms - gimbal_sine) > 1e-6) {
        assert_true(x->gimbal_shoulder == f->gimbal_shoulder);
    } else {
        st->flag_borderline++;
    }
    if (fabs(mw - gimbal_sine) > 1e-6) {
        assert_true(x->gimbal_wrist == f->gimbal_wrist);
    } else {
        st->flag_borderline++;
    }
}

static void test_posture_random(void **state)
{
    (void)state;
    const float gimbal_sine = sinf(1.0f * (float)(PI / 180.0));
    const fx_unit_t fx_gimbal_sine = fx_from_double((double)gimbal_sine, FX_UNIT_FRAC);
    posture_stats_t st = {{0}, {0}, {0}, 0, 0, 0, 0, 0, 0};
    test_rng_t rng = test_rng_seeded(371);
    for (int n = 0; n < 100000; n++) {
        float theta[7];
        random_joints(&rng, theta);
        arm_pose_t pose = arm_forward(theta, LU, LF);
        quat_t hand =
            n % 2 == 0 ? pose.qh : (quat_t){-pose.qh.w, -pose.qh.x, -pose.qh.y, -pose.qh.z};
        float sine = sinf(theta[3]);
        posture_t f;
        posture_compute(&f, pose.qs, sine, hand, NULL, gimbal_sine);
        fx_posture_t x;
        fx_posture_compute(&x, to_fixed(pose.qs), fx_from_double((double)sine, FX_UNIT_FRAC),
                           to_fixed(hand), NULL, fx_gimbal_sine);
        posture_d_t d;
        double margin;
        posture_d(&d, to_double(pose.qs), (double)sine, to_double(hand), NULL, &margin);
        compare_posture(&x, &f, &d, (double)gimbal_sine, &st, 0.05);
    }
    print_message("posture, random: %d samples, %d flags within 1e-6 of the threshold\n",
                  st.samples, st.flag_borderline);
    print_message("(float build vs double, theta1..7: %.2g %.2g %.2g %.2g %.2g %.2g %.2g rad)\n",
                  st.float_double[0], st.float_double[1], st.float_double[2], st.float_double[3],
                  st.float_double[4], st.float_double[5], st.float_double[6]);
    const char *names[7] = {"theta1", "theta2", "theta3", "theta4", "theta5", "theta6", "theta7"};
    const double bound_float[7] = {4e-7, 5e-7, 4e-7, 1.8e-7, 3e-6, 6e-7, 3.2e-6};
    const double bound_double[7] = {2.5e-8, 1.5e-8, 2.6e-8, 1.5e-8, 4.4e-8, 1.8e-8, 4.5e-8};
    double worst_float = 0.0, worst_double = 0.0;
    for (int j = 0; j < 7; j++) {
        char what[64];
        snprintf(what, sizeof what, "posture random: %s vs float", names[j]);
        report_angle(what, st.worst_float[j], bound_float[j]);
        snprintf(what, sizeof what, "posture random: %s vs double", names[j]);
        report_angle(what, st.worst_double[j], bound_double[j]);
        worst_float = fmax(worst_float, st.worst_float[j]);
        worst_double = fmax(worst_double, st.worst_double[j]);
    }
    print_message("posture random: worst joint %.3g deg from float, %.3g deg from double\n",
                  worst_float * DEG, worst_double * DEG);
    report("posture random: Q_w vs float (per component)", st.worst_qw_float, 2.6e-7, "");
    report("posture random: Q_w vs double (per component)", st.worst_qw_double * Q30, 3.7, "LSB");
    report("posture random: Q_e vs float (per component)", st.worst_qe_float, 1.8e-7, "");
}

/* A continuous walk of all seven joints with history (previous == posture itself, as the
 * estimator calls it), the hand quaternion's sign flipping at random, through theta2 = 0
 * and theta6 = 0. */
static void test_posture_walk(void **state)
{
    (void)state;
    const float gimbal_sine = sinf(1.0f * (float)(PI / 180.0));
    const fx_unit_t fx_gimbal_sine = fx_from_double((double)gimbal_sine, FX_UNIT_FRAC);
    posture_stats_t st = {{0}, {0}, {0}, 0, 0, 0, 0, 0, 0};
    int flagged_shoulder = 0, flagged_wrist = 0;
    for (int walk = 0; walk < 4; walk++) {
        test_rng_t rng = test_rng_seeded(381 + (uint64_t)walk);
        float theta[7] = {0.3f, 0.2f, -0.2f, 0.4f, 0.5f, 0.1f, -0.3f};
        float velocity[7] = {0};
        posture_t f;
        fx_posture_t x;
        posture_d_t d;
        double margin;
        for (int k = 0; k < 20000; k++) {
            for (int j = 0; j < 7; j++) {
                velocity[j] = 0.99f * velocity[j] + test_uniform(&rng, -1e-3f, 1e-3f);
                theta[j] += velocity[j];
            }
            /* The elbow stays within its range: reflected at the ends. */
            if (theta[3] > 1.5f || theta[3] < -1.0f) {
                velocity[3] = -velocity[3];
                theta[3] = theta[3] > 1.5f ? 1.5f : -1.0f;
            }
            arm_pose_t pose = arm_forward(theta, LU, LF);
            quat_t hand = test_uniform(&rng, 0.0f, 1.0f) < 0.5f
                              ? pose.qh
                              : (quat_t){-pose.qh.w, -pose.qh.x, -pose.qh.y, -pose.qh.z};
            float sine = sinf(theta[3]);
            fx_quat_t fqs = to_fixed(pose.qs), fhand = to_fixed(hand);
            fx_unit_t fsine = fx_from_double((double)sine, FX_UNIT_FRAC);
            if (k == 0) {
                posture_compute(&f, pose.qs, sine, hand, NULL, gimbal_sine);
                fx_posture_compute(&x, fqs, fsine, fhand, NULL, fx_gimbal_sine);
                posture_d(&d, to_double(pose.qs), (double)sine, to_double(hand), NULL, &margin);
            } else {
                posture_compute(&f, pose.qs, sine, hand, &f, gimbal_sine);
                fx_posture_compute(&x, fqs, fsine, fhand, &x, fx_gimbal_sine);
                posture_d_t previous = d;
                posture_d(&d, to_double(pose.qs), (double)sine, to_double(hand), &previous,
                          &margin);
            }
            if (margin < 1e-4) {
                st.near_ties++;
            }
            flagged_shoulder += x.gimbal_shoulder ? 1 : 0;
            flagged_wrist += x.gimbal_wrist ? 1 : 0;
            compare_posture(&x, &f, &d, (double)gimbal_sine, &st, 0.05);
        }
    }
    print_message("posture walk: %d samples, %d / %d flagged near theta2 / theta6 singular, %d "
                  "flags within 1e-6 of the threshold, %d near ties\n",
                  st.samples, flagged_shoulder, flagged_wrist, st.flag_borderline, st.near_ties);
    assert_true(flagged_shoulder > 10 && flagged_wrist > 10);
    print_message("(float build vs double, theta1..7: %.2g %.2g %.2g %.2g %.2g %.2g %.2g rad)\n",
                  st.float_double[0], st.float_double[1], st.float_double[2], st.float_double[3],
                  st.float_double[4], st.float_double[5], st.float_double[6]);
    double worst_float = 0.0, worst_double = 0.0;
    for (int j = 0; j < 7; j++) {
        worst_float = fmax(worst_float, st.worst_float[j]);
        worst_double = fmax(worst_double, st.worst_double[j]);
    }
    report_angle("posture walk: worst joint vs float", worst_float, 4e-6);
    report_angle("posture walk: worst joint vs double", worst_double, 4.5e-8);
    report("posture walk: Q_w vs float (per component)", st.worst_qw_float, 2.7e-7, "");
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_elbow_sine),
        cmocka_unit_test(test_wrist_in_upper_arm),
        cmocka_unit_test(test_elbow_quat),
        cmocka_unit_test(test_arctangent_whole_range),
        cmocka_unit_test(test_zxz_default_branch),
        cmocka_unit_test(test_zxz_continuous_trajectories),
        cmocka_unit_test(test_zxz_gimbal_rules),
        cmocka_unit_test(test_turns_and_limit),
        cmocka_unit_test(test_posture_random),
        cmocka_unit_test(test_posture_walk),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
