/* Hamilton quaternion algebra (docs/method.md).
 *
 * Tolerances: float32 epsilon is 1.2e-7. A quaternion product component is a sum of four
 * products of values <= 1, so it carries a few ulp of values ~1 (<= 4e-7); chains of two or
 * three products or a matrix product double that, hence 1e-6 and 2e-6 below. */
#include "test_support.h"

#include <math.h>

#define PI_D 3.14159265358979323846

/* A few ulp of values ~1 after one product. */
#define TOL_PRODUCT 5e-7f
/* Two or three chained products, or a 3x3 matrix product of such entries. */
#define TOL_CHAIN 1.5e-6f

static quat_t scaled(quat_t q, float s)
{
    return (quat_t){q.w * s, q.x * s, q.y * s, q.z * s};
}

static quat_t pure(vec3_t v)
{
    return (quat_t){0.0f, v.x, v.y, v.z};
}

static void matrix_product(float a[3][3], float b[3][3], float c[3][3])
{
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++) {
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
}

static vec3_t matrix_apply(float m[3][3], vec3_t v)
{
    return (vec3_t){m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
                    m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
                    m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z};
}

static void test_vec3_helpers(void **state)
{
    (void)state;
    vec3_t x = {1.0f, 0.0f, 0.0f}, y = {0.0f, 1.0f, 0.0f}, z = {0.0f, 0.0f, 1.0f};
    /* Right-handed cross product, exact on basis vectors. */
    assert_vec3_near(vec3_cross(x, y), z, 0.0f);
    assert_vec3_near(vec3_cross(y, z), x, 0.0f);
    assert_vec3_near(vec3_cross(z, x), y, 0.0f);
    vec3_t a = {1.0f, -2.0f, 3.0f}, b = {-4.0f, 5.0f, 0.5f};
    /* Small integers and halves: every operation below is exact in float. */
    assert_vec3_near(vec3_add(a, b), ((vec3_t){-3.0f, 3.0f, 3.5f}), 0.0f);
    assert_vec3_near(vec3_sub(a, b), ((vec3_t){5.0f, -7.0f, 2.5f}), 0.0f);
    assert_vec3_near(vec3_scale(a, -2.0f), ((vec3_t){-2.0f, 4.0f, -6.0f}), 0.0f);
    assert_near(vec3_dot(a, b), -12.5f, 0.0f);
    assert_vec3_near(vec3_cross(a, b), ((vec3_t){-16.0f, -12.5f, -3.0f}), 0.0f);
    assert_near(vec3_norm((vec3_t){2.0f, 3.0f, 6.0f}), 7.0f, 0.0f);
}

static void test_identity_element(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(101);
    for (int n = 0; n < 200; n++) {
        quat_t q = scaled(test_random_quat(&rng), test_uniform(&rng, 0.2f, 3.0f));
        /* Multiplying by 1 and by 0 only: exact. */
        assert_quat_near(quat_multiply(QUAT_IDENTITY, q), q, 0.0f);
        assert_quat_near(quat_multiply(q, QUAT_IDENTITY), q, 0.0f);
    }
}

static void test_hamilton_basis(void **state)
{
    (void)state;
    quat_t i = {0.0f, 1.0f, 0.0f, 0.0f}, j = {0.0f, 0.0f, 1.0f, 0.0f};
    quat_t k = {0.0f, 0.0f, 0.0f, 1.0f}, minus_one = {-1.0f, 0.0f, 0.0f, 0.0f};
    /* Hamilton (not JPL): ij = k, jk = i, ki = j, ijk = -1. Exact. */
    assert_quat_near(quat_multiply(i, j), k, 0.0f);
    assert_quat_near(quat_multiply(j, k), i, 0.0f);
    assert_quat_near(quat_multiply(k, i), j, 0.0f);
    assert_quat_near(quat_multiply(j, i), scaled(k, -1.0f), 0.0f);
    assert_quat_near(quat_multiply(quat_multiply(i, j), k), minus_one, 0.0f);
    assert_quat_near(quat_multiply(i, i), minus_one, 0.0f);
}

static void test_associativity(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(102);
    for (int n = 0; n < 500; n++) {
        quat_t p = test_random_quat(&rng), q = test_random_quat(&rng), r = test_random_quat(&rng);
        quat_t left = quat_multiply(quat_multiply(p, q), r);
        quat_t right = quat_multiply(p, quat_multiply(q, r));
        /* Two products each side, unit factors. */
        assert_quat_near(left, right, TOL_CHAIN);
    }
}

static void test_conjugate_is_inverse(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(103);
    for (int n = 0; n < 500; n++) {
        float s = test_uniform(&rng, 0.5f, 2.0f);
        quat_t q = scaled(test_random_quat(&rng), s);
        quat_t expected = {quat_dot(q, q), 0.0f, 0.0f, 0.0f};
        /* q q* = q* q = |q|^2: terms of size <= s^2 = 4, a few ulp of 4 each. */
        assert_quat_near(quat_multiply(q, quat_conjugate(q)), expected, 4.0f * TOL_PRODUCT);
        assert_quat_near(quat_multiply(quat_conjugate(q), q), expected, 4.0f * TOL_PRODUCT);
        /* (pq)* = q* p*, exact up to the products' own rounding (identical operations). */
        quat_t p = test_random_quat(&rng);
        assert_quat_near(quat_conjugate(quat_multiply(p, q)),
                         quat_multiply(quat_conjugate(q), quat_conjugate(p)), 2.0f * TOL_PRODUCT);
        /* For a unit q: q* q = identity. */
        quat_t u = test_random_quat(&rng);
        assert_quat_near(quat_multiply(quat_conjugate(u), u), QUAT_IDENTITY, TOL_PRODUCT);
    }
}

static void test_norm_multiplicative(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(104);
    for (int n = 0; n < 500; n++) {
        quat_t p = scaled(test_random_quat(&rng), test_uniform(&rng, 0.3f, 3.0f));
        quat_t q = scaled(test_random_quat(&rng), test_uniform(&rng, 0.3f, 3.0f));
        float expected = quat_norm(p) * quat_norm(q);
        /* Relative: a few ulp through the product, the squares and the sqrt. */
        assert_near(quat_norm(quat_multiply(p, q)), expected, 1e-6f * expected);
    }
}

static void test_matrix_of_product(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(105);
    for (int n = 0; n < 500; n++) {
        quat_t p = test_random_quat(&rng), q = test_random_quat(&rng);
        float rp[3][3], rq[3][3], rpq[3][3], product[3][3];
        quat_to_matrix(p, rp);
        quat_to_matrix(q, rq);
        quat_to_matrix(quat_multiply(p, q), rpq);
        matrix_product(rp, rq, product);
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                /* Entries ~1, sums of three products of entries carrying a few ulp. */
                assert_near(rpq[i][j], product[i][j], TOL_CHAIN);
            }
        }
        /* Orthonormal with determinant +1. */
        float rt_r[3][3], rt[3][3];
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                rt[i][j] = rp[j][i];
            }
        }
        matrix_product(rt, rp, rt_r);
        for (int i = 0; i < 3; i++) {
            for (int j = 0; j < 3; j++) {
                assert_near(rt_r[i][j], i == j ? 1.0f : 0.0f, TOL_CHAIN);
            }
        }
        float det = rp[0][0] * (rp[1][1] * rp[2][2] - rp[1][2] * rp[2][1]) -
                    rp[0][1] * (rp[1][0] * rp[2][2] - rp[1][2] * rp[2][0]) +
                    rp[0][2] * (rp[1][0] * rp[2][1] - rp[1][1] * rp[2][0]);
        assert_near(det, 1.0f, 2.0f * TOL_CHAIN);
    }
}

static void test_known_rotations(void **state)
{
    (void)state;
    /* An active rotation by +90 degrees about z takes x to y (right hand), about x takes y to
     * z, about y takes z to x. cos/sin(pi/4) round to 1 ulp, so a few ulp of values ~1. */
    float h = (float)(0.5 * sqrt(2.0));
    quat_t qz = {h, 0.0f, 0.0f, h}, qx = {h, h, 0.0f, 0.0f}, qy = {h, 0.0f, h, 0.0f};
    assert_vec3_near(quat_rotate(qz, ((vec3_t){1.0f, 0.0f, 0.0f})), ((vec3_t){0.0f, 1.0f, 0.0f}),
                     TOL_PRODUCT);
    assert_vec3_near(quat_rotate(qx, ((vec3_t){0.0f, 1.0f, 0.0f})), ((vec3_t){0.0f, 0.0f, 1.0f}),
                     TOL_PRODUCT);
    assert_vec3_near(quat_rotate(qy, ((vec3_t){0.0f, 0.0f, 1.0f})), ((vec3_t){1.0f, 0.0f, 0.0f}),
                     TOL_PRODUCT);
    /* The matrix agrees: R(qz) column 0 is y. */
    float m[3][3];
    quat_to_matrix(qz, m);
    assert_near(m[0][0], 0.0f, TOL_PRODUCT);
    assert_near(m[1][0], 1.0f, TOL_PRODUCT);
    assert_near(m[2][0], 0.0f, TOL_PRODUCT);
    assert_near(m[0][1], -1.0f, TOL_PRODUCT);
    /* The inverse rotation takes y back to x. */
    assert_vec3_near(quat_rotate_inverse(qz, ((vec3_t){0.0f, 1.0f, 0.0f})),
                     ((vec3_t){1.0f, 0.0f, 0.0f}), TOL_PRODUCT);
}

static void test_rotate_matches_sandwich_and_matrix(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(106);
    for (int n = 0; n < 1000; n++) {
        quat_t q = test_random_quat(&rng);
        vec3_t v = test_random_vec3(&rng, -2.0f, 2.0f);
        vec3_t rotated = quat_rotate(q, v);
        /* q v q* by two products. */
        quat_t sandwich = quat_multiply(quat_multiply(q, pure(v)), quat_conjugate(q));
        float m[3][3];
        quat_to_matrix(q, m);
        vec3_t by_matrix = matrix_apply(m, v);
        /* |v| <= 3.5: a few ulp of values ~3.5 through two products. */
        float tol = 3.5f * TOL_CHAIN;
        assert_near(sandwich.w, 0.0f, tol);
        assert_vec3_near(rotated, ((vec3_t){sandwich.x, sandwich.y, sandwich.z}), tol);
        assert_vec3_near(rotated, by_matrix, tol);
        /* Rotation preserves length. */
        assert_near(vec3_norm(rotated), vec3_norm(v), tol);
        /* R^T v by the inverse equals q* v q and the transposed matrix. */
        vec3_t back = quat_rotate_inverse(q, v);
        quat_t inverse_sandwich = quat_multiply(quat_multiply(quat_conjugate(q), pure(v)), q);
        assert_vec3_near(
            back, ((vec3_t){inverse_sandwich.x, inverse_sandwich.y, inverse_sandwich.z}), tol);
        vec3_t by_transpose = {m[0][0] * v.x + m[1][0] * v.y + m[2][0] * v.z,
                               m[0][1] * v.x + m[1][1] * v.y + m[2][1] * v.z,
                               m[0][2] * v.x + m[1][2] * v.y + m[2][2] * v.z};
        assert_vec3_near(back, by_transpose, tol);
    }
}

static void test_rotate_inverse_inverts_rotate(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(107);
    for (int n = 0; n < 1000; n++) {
        quat_t q = test_random_quat(&rng);
        vec3_t v = test_random_vec3(&rng, -2.0f, 2.0f);
        float tol = 3.5f * TOL_CHAIN; /* two rotations of a vector up to 3.5 long */
        assert_vec3_near(quat_rotate_inverse(q, quat_rotate(q, v)), v, tol);
        assert_vec3_near(quat_rotate(q, quat_rotate_inverse(q, v)), v, tol);
        /* The composition rule on vectors: R(pq) v = R(p) R(q) v. */
        quat_t p = test_random_quat(&rng);
        assert_vec3_near(quat_rotate(quat_multiply(p, q), v), quat_rotate(p, quat_rotate(q, v)),
                         2.0f * tol);
    }
}

static void test_rotation_vector_large_angles(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(108);
    const double angles[] = {1.0000001e-3, 2e-3,    0.1, 0.5, 1.0,  2.0,
                             3.0,          3.14159, 4.0, 6.0, 6.28, 9.0};
    for (size_t a = 0; a < sizeof angles / sizeof angles[0]; a++) {
        for (int n = 0; n < 20; n++) {
            vec3_t axis = test_random_unit_vec3(&rng);
            vec3_t r = vec3_scale(axis, (float)angles[a]);
            /* The reference from the float r actually passed. */
            double angle = test_norm_d(r);
            vec3_t unit = {(float)((double)r.x / angle), (float)((double)r.y / angle),
                           (float)((double)r.z / angle)};
            /* cos/sin of a float argument up to 4.5 and a quotient (or, below 0.05 rad, their
             * series): a few ulp of values ~1. */
            assert_quat_near(quat_from_rotation_vector(r), test_quat_axis_angle(unit, angle),
                             TOL_PRODUCT);
        }
    }
}

static void test_rotation_vector_small_angle_series(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(109);
    /* Below 0.05 rad a series to h^4 (h = a/2) replaces cos(h) and sin(h)/a. Its truncation
     * error, < 4e-13, is far below float resolution: the result must match the exact form
     * to 1 ulp of the components (w ~1, ulp 1.2e-7; x ~angle/2, ulp ~angle * 6e-8); 0.0501
     * checks the switch to cosf/sinf. */
    const double angles[] = {0.0,  1e-30, 1e-12, 1e-8,   1e-6, 1e-4,  5e-4,
                             1e-3, 1e-2,  0.03,  0.0499, 0.05, 0.0501};
    for (size_t a = 0; a < sizeof angles / sizeof angles[0]; a++) {
        for (int n = 0; n < 20; n++) {
            vec3_t axis = test_random_unit_vec3(&rng);
            vec3_t r = vec3_scale(axis, (float)angles[a]);
            double angle = test_norm_d(r);
            double scale = angle > 0.0 ? sin(0.5 * angle) / angle : 0.5;
            quat_t q = quat_from_rotation_vector(r);
            assert_near(q.w, (float)cos(0.5 * angle), 1.2e-7f);
            float tol = 2.0f * (float)(angles[a] * 0.5) * 1.2e-7f + 1e-37f;
            assert_near(q.x, (float)((double)r.x * scale), tol);
            assert_near(q.y, (float)((double)r.y * scale), tol);
            assert_near(q.z, (float)((double)r.z * scale), tol);
            assert_near(quat_norm(q), 1.0f, 2.4e-7f);
        }
    }
    /* Zero is the identity, exactly. */
    assert_quat_near(quat_from_rotation_vector((vec3_t){0.0f, 0.0f, 0.0f}), QUAT_IDENTITY, 0.0f);
}

static void test_rotation_vector_composes_about_one_axis(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(110);
    for (int n = 0; n < 500; n++) {
        vec3_t axis = test_random_unit_vec3(&rng);
        /* Angles of both branches (small and large), of either sign. */
        float a = n % 2 ? test_uniform(&rng, -3.0f, 3.0f) : test_uniform(&rng, -9e-4f, 9e-4f);
        float b = test_uniform(&rng, -3.0f, 3.0f);
        quat_t qa = quat_from_rotation_vector(vec3_scale(axis, a));
        quat_t qb = quat_from_rotation_vector(vec3_scale(axis, b));
        quat_t qab = quat_from_rotation_vector(vec3_scale(axis, a + b));
        /* Exact equality (not only the same rotation: angles add on the 4 pi cover); a few ulp
         * of values ~1 through one product plus the rounding of a + b (<= 6 * 6e-8 / 2). */
        assert_quat_near(quat_multiply(qa, qb), qab, 2.0f * TOL_PRODUCT);
        /* They commute. */
        assert_quat_near(quat_multiply(qb, qa), qab, 2.0f * TOL_PRODUCT);
    }
}

static void test_angle_between(void **state)
{
    (void)state;
    test_rng_t rng = test_rng_seeded(111);
    const double angles[] = {0.0, 1e-3, 0.01, 0.3, 1.0, 2.0, 3.0, 3.14};
    for (size_t a = 0; a < sizeof angles / sizeof angles[0]; a++) {
        for (int n = 0; n < 50; n++) {
            quat_t p = test_random_quat(&rng);
            quat_t d = test_quat_axis_angle(test_random_unit_vec3(&rng), angles[a]);
            quat_t q = quat_multiply(p, d);
            /* The relative quaternion p* q carries a few ulp of values ~1 (absolute), so the
             * angle carries twice that: 2e-6 absolute, at every angle. */
            assert_near(quat_angle_between(p, q), (float)angles[a], 2e-6f);
            /* Symmetric, and -q is the same rotation (double cover folded). */
            assert_near(quat_angle_between(q, p), (float)angles[a], 2e-6f);
            assert_near(quat_angle_between(p, scaled(q, -1.0f)), (float)angles[a], 2e-6f);
            /* A turn by 2 pi - t is a turn by t the other way. */
            quat_t far = quat_multiply(
                p, test_quat_axis_angle(test_random_unit_vec3(&rng), 2.0 * PI_D - angles[a]));
            assert_near(quat_angle_between(p, far), (float)angles[a], 2e-6f);
        }
    }
    /* Exactly opposite: pi. */
    assert_near(quat_angle_between(QUAT_IDENTITY, (quat_t){0.0f, 0.0f, 1.0f, 0.0f}), (float)PI_D,
                2.4e-7f);
}

static void test_normalise(void **state)
{
    (void)state;
    /* Zero (and negative zero) give the identity exactly. */
    assert_quat_near(quat_normalise((quat_t){0.0f, 0.0f, 0.0f, 0.0f}), QUAT_IDENTITY, 0.0f);
    assert_quat_near(quat_normalise((quat_t){-0.0f, 0.0f, -0.0f, 0.0f}), QUAT_IDENTITY, 0.0f);
    test_rng_t rng = test_rng_seeded(112);
    for (int n = 0; n < 500; n++) {
        quat_t u = test_random_quat(&rng);
        float s = expf(test_uniform(&rng, -20.0f, 20.0f));
        quat_t q = quat_normalise(scaled(u, s));
        /* Same direction, unit: a few ulp of values ~1 (the scaling itself rounds). */
        assert_quat_near(q, u, TOL_PRODUCT);
        assert_near(quat_norm(q), 1.0f, 3.6e-7f);
        /* A negative scale keeps the sign: normalise is not a canonicaliser. */
        assert_quat_near(quat_normalise(scaled(u, -s)), scaled(u, -1.0f), TOL_PRODUCT);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_vec3_helpers),
        cmocka_unit_test(test_identity_element),
        cmocka_unit_test(test_hamilton_basis),
        cmocka_unit_test(test_associativity),
        cmocka_unit_test(test_conjugate_is_inverse),
        cmocka_unit_test(test_norm_multiplicative),
        cmocka_unit_test(test_matrix_of_product),
        cmocka_unit_test(test_known_rotations),
        cmocka_unit_test(test_rotate_matches_sandwich_and_matrix),
        cmocka_unit_test(test_rotate_inverse_inverts_rotate),
        cmocka_unit_test(test_rotation_vector_large_angles),
        cmocka_unit_test(test_rotation_vector_small_angle_series),
        cmocka_unit_test(test_rotation_vector_composes_about_one_axis),
        cmocka_unit_test(test_angle_between),
        cmocka_unit_test(test_normalise),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
