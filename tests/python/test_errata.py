"""One test per erratum of docs/method.md: the printed form fails where it matters, the
corrected form (the one the twin and the C core implement) does not."""
import numpy as np
import pytest

from armpose import kinematics as K
from armpose import quat as Q
from armpose import simulate, twin

LU, LF, DA, DB = 0.30, 0.27, 0.10, 0.22
RNG = np.random.default_rng(2006)


def random_posture():
    return np.radians([RNG.uniform(-30, 60), RNG.uniform(25, 80), RNG.uniform(-40, 40),
                       RNG.uniform(-50, 40), RNG.uniform(-30, 30), RNG.uniform(25, 70),
                       RNG.uniform(-30, 30)])


def test_eq6_active_rotation_is_q_u_qconj():
    q = Q.qz(np.pi / 2)
    u = np.r_[0.0, 1.0, 0.0, 0.0]
    active = Q.multiply(Q.multiply(q, u), Q.conjugate(q))[1:]
    printed = Q.multiply(Q.multiply(Q.conjugate(q), u), q)[1:]
    assert np.allclose(active, [0, 1, 0], atol=1e-15)      # +90 degrees about z
    assert np.allclose(printed, [0, -1, 0], atol=1e-15)    # the frame rotation, -90


def test_eq9_norm_factor_is_wrong_for_non_unit_q():
    q = 2.0 * Q.normalise(RNG.normal(size=4))
    u = RNG.normal(size=3)
    sandwich = Q.multiply(Q.multiply(Q.conjugate(q), np.r_[0.0, u]), q)[1:]
    n2 = q @ q
    assert np.allclose(sandwich, n2 * Q.rotate_inverse(Q.normalise(q), u), atol=1e-12)
    printed = Q.rotate_inverse(Q.normalise(q), u) * n2 / np.sqrt(n2)   # M(Q) with 1/|Q|
    assert not np.allclose(printed, sandwich, atol=1e-3)


def test_eq5_cross_weighting_cancels_dynamics():
    columns = simulate.simulate('fast', 2.0, 3, ideal=True)
    f_a = np.column_stack([columns[f'acc_a_{a}'] for a in 'xyz'])
    f_b = np.column_stack([columns[f'acc_b_{a}'] for a in 'xyz'])
    qs = np.column_stack([columns[f'true_qs{i}'] for i in range(4)])
    truth = Q.rotate_inverse(qs, [0.0, 0.0, 9.81])
    corrected = twin.two_point_gravity(f_a, f_b, DA, DB)
    l_a, l_b = -DA, -DB
    printed = (l_a * f_a - l_b * f_b) / (l_a - l_b)
    assert np.abs(corrected - truth).max() < 1e-6
    assert np.abs(printed - truth).max() > 1.0   # m/s^2, i.e. ~6 degrees of tilt


def test_eq12_arcsine_matches_this_elbow_convention():
    theta = random_posture()
    wrist = K.forward(theta, LU, LF)[5]
    s, out = K.elbow_sine_from_wrist(wrist, LU, LF)
    assert not out
    assert np.arcsin(s) == pytest.approx(theta[3], abs=1e-12)
    # The law of cosines gives the interior elbow angle, pi/2 + theta4 in this convention.
    interior = np.arccos((LU ** 2 + LF ** 2 - wrist @ wrist) / (2 * LU * LF))
    assert interior == pytest.approx(np.pi / 2 + theta[3], abs=1e-12)


def test_eq13_14_robust_phi2_reproduces_w0_prime():
    for theta4 in np.radians([-80, -50, 0, 40, 80]):
        cfg = twin.Config()
        direct = K.wrist_in_upper_arm(theta4, LU, LF)
        assert np.allclose(twin.wrist_in_upper_arm(np.sin(theta4), cfg), direct, atol=1e-15)


def test_eq20_gravity_sign():
    cfg = twin.Config()
    theta = random_posture()
    qs, _, _, _, _, wrist = K.forward(theta, LU, LF)
    w_upper = K.wrist_in_upper_arm(theta[3], LU, LF)
    y = np.r_[Q.rotate_inverse(qs, [0, 0, 9.81]), wrist]
    right = twin.GaussNewton(cfg).global_fit(y, w_upper)
    wrong = twin.GaussNewton(cfg.with_(gravity_mps2=-9.81)).global_fit(y, w_upper)
    assert Q.angle_between(right, qs) < 1e-8
    assert np.degrees(Q.angle_between(wrong, qs)) > 90.0


def test_eq22_step_must_be_renormalised():
    q = Q.normalise(RNG.normal(size=4))
    v = np.r_[0.02, -0.01, 0.03]
    stepped = Q.multiply(q, np.r_[1.0, v])
    assert abs(np.linalg.norm(stepped) - np.sqrt(1 + v @ v)) < 1e-15
    # The Gibbs vector is tan(angle/2): the rotation of the step is 2 atan|v|.
    assert Q.angle_between(q, Q.normalise(stepped)) == pytest.approx(
        2 * np.arctan(np.linalg.norm(v)), rel=1e-12)


def test_eq31_jacobian_matches_finite_differences():
    cfg = twin.Config()
    gn = twin.GaussNewton(cfg)
    q = Q.normalise(RNG.normal(size=4))
    w_upper = K.wrist_in_upper_arm(0.3, LU, LF)
    h = 1e-6
    numeric = np.column_stack([
        -(gn.predict(Q.normalise(Q.multiply(q, np.r_[1.0, h * e])), w_upper)
          - gn.predict(Q.normalise(Q.multiply(q, np.r_[1.0, -h * e])), w_upper)) / (2 * h)
        for e in np.eye(3)])
    assert np.allclose(gn.jacobian(q, w_upper), numeric, atol=1e-7)


def test_eq35_printed_rate_model_is_unstable():
    """Without gyro updates (saturation) the rate follows the model alone for a while."""
    cfg = twin.Config()
    ekf = twin.Ekf(cfg, np.r_[1.0, 0, 0, 0])
    ekf.x[:3] = [1.0, -0.5, 0.2]
    for _ in range(1000):
        ekf.predict_rate(1e-3)
    assert np.allclose(ekf.x[:3], np.exp(-2.0) * np.r_[1.0, -0.5, 0.2], rtol=1e-12)
    printed = np.exp(+1.0 / cfg.rate_time_constant_s) * np.r_[1.0, -0.5, 0.2]
    assert np.linalg.norm(printed) > 7 * np.linalg.norm(ekf.x[:3])


def test_eq36_bias_without_random_walk_stops_learning():
    """With b' = 0 the bias variance, and with it the bias gain, keeps falling (here like 1/t);
    with a small random walk it settles, so the estimate can follow a drifting bias."""
    cfg = twin.Config()
    ratios = {}
    for walk in (0.0, 1e-4):
        ekf = twin.Ekf(cfg.with_(bias_walk_radps_rthz=walk), np.r_[1.0, 0, 0, 0])
        variance = []
        for step in range(1, 16001):
            ekf.predict_rate(1e-3)
            ekf.update_gyro(np.zeros(3), [True] * 3)
            ekf.propagate_attitude(1e-3)
            ekf.update_attitude(np.r_[1.0, 0, 0, 0])
            if step in (8000, 16000):
                variance.append(ekf.p[3, 3])
        ratios[walk] = variance[1] / variance[0]
    print(ratios)
    assert ratios[0.0] < 0.6           # still falling with t
    assert ratios[1e-4] > 0.9          # settled


def run_fast(cfg_changes=None, transition=None, seconds=4.0, seed=5):
    columns = simulate.simulate('fast', seconds, seed)
    cfg = twin.Config().with_(**(cfg_changes or {}))
    original = twin.Ekf.attitude_transition
    if transition is not None:
        twin.Ekf.attitude_transition = transition
    try:
        out = twin.run(columns, cfg)
    finally:
        twin.Ekf.attitude_transition = original
    est = np.column_stack([out[f'qs{i}'] for i in range(4)])
    truth = np.column_stack([columns[f'true_qs{i}'] for i in range(4)])
    settled = np.asarray(columns['t']) >= 2.0
    return np.degrees(np.sqrt(np.mean(Q.angle_between(est, truth)[settled] ** 2)))


def printed_eq37_transition(self, dt):
    """Q' = exp(Omega dt) * Q: the base-frame order of the printed eq 37."""
    rate, q = self.x[:3], self.x[6:]
    dq = Q.exp_rotation(rate * dt)
    f = np.eye(10)
    f[6:, :3] = 0.5 * dt * Q.right_matrix(q)[:, 1:]
    f[6:, 6:] = Q.left_matrix(dq)
    return np.r_[self.x[:6], Q.multiply(dq, q)], f


def test_eq37_body_rates_multiply_on_the_right():
    right = run_fast()
    printed = run_fast(transition=printed_eq37_transition)
    assert right < 0.06
    assert printed > 10 * right


def test_kalman_quaternion_sign_alignment():
    cfg = twin.Config()
    q = Q.normalise(RNG.normal(size=4))
    aligned = twin.Ekf(cfg, q)
    aligned.update_attitude(-q)
    assert np.allclose(aligned.x[6:], q, atol=1e-12)
    # Without the alignment the update would pull the state through the origin.
    naive = twin.Ekf(cfg, q)
    naive._update(np.hstack([np.zeros((4, 6)), np.eye(4)]), -q, np.eye(4) * cfg.initial_quat_var)
    assert np.linalg.norm(naive.x[6:]) < 0.1


def test_gimbal_postures_keep_sums_continuous():
    q = K.zxz_to_quat([0.4, 0.0, 0.3])
    angles, gimbal = K.zxz_from_quat(q, previous=[0.1, 0.01, 0.5])
    assert gimbal
    assert angles[0] == pytest.approx(0.1)
    assert angles[0] + angles[2] == pytest.approx(0.7, abs=1e-12)


@pytest.mark.parametrize('start, end', [(0.3, -0.3), (np.pi - 0.3, np.pi + 0.3)])
def test_zxz_inverse_is_continuous_through_gimbal(start, end):
    """A sweep of l2 through 0 and through pi, from the default branch (l2 in [0, pi]) and
    fed its previous solution, never jumps and comes out past the singular posture."""
    previous = None
    for l2 in np.linspace(start, end, 301):
        q = K.zxz_to_quat([0.8, l2, -0.4])
        angles, _ = K.zxz_from_quat(q, previous)
        if previous is not None:
            assert np.max(np.abs(angles - previous)) < 0.01
        previous = angles
    assert previous == pytest.approx([0.8, end, -0.4], abs=1e-9)
