"""The float64 twin of the C estimator: the same pipeline, written for clarity.

It is the accuracy reference and the source of the C tests' golden vectors, so it follows
firmware/estimator.c step for step, but in the textbook forms: the Gauss-Newton Jacobian of
eq 31 as a 6x3 matrix, the Kalman update as one 7-row batch in Joseph form (the C code
applies the rows one at a time, which is equal in exact arithmetic).
"""
from dataclasses import dataclass, field, replace

import numpy as np

from . import kinematics as K
from . import quat as Q

G = 9.81
DEG = np.pi / 180.0
# estimator_types.h: the shortest sample interval accepted, and the wrist noise allowed on
# top of the wrist's speed bound.
MIN_DT_S = np.float32(1e-4)
WRIST_SLACK_M = 1e-3

FLAG_INITIALISING = 1 << 0
FLAG_TRACKING = 1 << 1
FLAG_GYRO_ONLY = 1 << 2
FLAG_WRIST_OUT_OF_REACH = 1 << 3
FLAG_GIMBAL_THETA2 = 1 << 4
FLAG_GIMBAL_THETA6 = 1 << 5
FLAG_INPUT_REJECTED = 1 << 6
FLAG_ACCEL_SATURATED = 1 << 7
FLAG_GYRO_SATURATED = 1 << 8
FLAG_RESTARTED = 1 << 9
FLAG_POSE_STALE = 1 << 10
FLAG_MODEL_MISMATCH = 1 << 11
# Input-only sensor_flags bits: gyro axes a front end could not measure (estimator.h).
INPUT_GYRO_UNUSABLE = (1 << 16, 1 << 17, 1 << 18)

FLAG_NAMES = {
    FLAG_INITIALISING: 'initialising', FLAG_TRACKING: 'tracking', FLAG_GYRO_ONLY: 'gyro_only',
    FLAG_WRIST_OUT_OF_REACH: 'wrist_out_of_reach', FLAG_GIMBAL_THETA2: 'gimbal_theta2',
    FLAG_GIMBAL_THETA6: 'gimbal_theta6', FLAG_INPUT_REJECTED: 'input_rejected',
    FLAG_ACCEL_SATURATED: 'accel_saturated', FLAG_GYRO_SATURATED: 'gyro_saturated',
    FLAG_RESTARTED: 'restarted', FLAG_POSE_STALE: 'pose_stale',
    FLAG_MODEL_MISMATCH: 'model_mismatch',
}
# estimator.c: the fraction of alpha x p_r the compensation may miss, for the fit's weights.
LEVER_ALPHA_ERROR = 0.5


@dataclass
class Config:
    """Mirrors estimator_config_t and estimator_config_default()."""
    upper_arm_m: float = 0.30
    forearm_m: float = 0.27
    # Points A and B in upper-arm axes (z along the humerus towards the shoulder); a bare
    # number D is a point on the axis, 0,0,-D, as armpose-sim's --accel-a D.
    accel_a_m: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -0.10]))
    accel_b_m: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -0.22]))
    gravity_mps2: float = G
    handle_offset: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    # The shoulder centre in the robot frame, and the board on the arm (v_arm = R(mount)
    # v_board): the readings are in board axes, the filter and the fit work there.
    shoulder_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    mount: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    rate_time_constant_s: float = 0.5
    rate_sigma_radps: float = 1.5
    bias_walk_radps_rthz: float = 1e-5
    quat_walk_rthz: float = 1e-6
    gyro_sigma_radps: float = 7e-3
    attitude_noise_from_fit: bool = True
    attitude_sigma: float = 1e-3
    initial_rate_var: float = 1.0
    initial_bias_var: float = 0.03 ** 2
    initial_quat_var: float = 1e-4
    gn_iterations: int = 1
    gn_initial_iterations: int = 30
    gn_step_tolerance: float = 1e-6
    gn_damping: float = 1e-6
    gn_gravity_sigma_mps2: float = 0.045
    gn_wrist_sigma_m: float = 2e-4
    gate_enabled: bool = True
    accel_range_mps2: float = 1.7 * G
    gyro_range_radps: float = 150.0 * DEG
    saturation_fraction: float = 0.97
    gravity_gate_mps2: float = 1.0
    gate_holdoff_s: float = 0.05
    accel_filter_hz: float = 50.0
    gyro_filter_hz: float = 40.0
    angular_accel_bandwidth_hz: float = 50.0
    max_accel_mps2: float = 20.0 * G
    max_rate_radps: float = 20.0
    hand_norm_tolerance: float = 0.05
    min_wrist_distance_m: float = 0.01
    wrist_reach_margin_m: float = 0.05
    max_wrist_speed_mps: float = 10.0
    max_gap_s: float = 0.1
    settle_time_s: float = 1.0
    mismatch_cost_threshold: float = 10.0
    mismatch_time_constant_s: float = 0.3
    gimbal_flag_rad: float = 1.0 * DEG

    def with_(self, **changes):
        return replace(self, **changes)


def skew(u):
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


def two_point_gravity(f_a, f_b, d_a, d_b):
    """Eq 5 cross-weighted (docs/method.md) with L = -d."""
    l_a, l_b = -d_a, -d_b
    return (l_a * np.asarray(f_b) - l_b * np.asarray(f_a)) / (l_a - l_b)


def point_position(value):
    """A point of the config in upper-arm axes; a bare number is a distance down the axis."""
    if np.ndim(value) == 0:
        return np.array([0.0, 0.0, -float(value)])
    return np.asarray(value, dtype=float)


def two_point_lever(p_a, p_b):
    """p_r = w_A p_A + w_B p_B with the weights of eq 5 (two_point_gravity_init)."""
    d_a, d_b = -p_a[2], -p_b[2]
    span = d_b - d_a
    w_a, w_b = d_b / span, -d_a / span
    # Along the axis the weighted sum is zero by construction, not by rounding.
    return np.array([w_a * p_a[0] + w_b * p_b[0], w_a * p_a[1] + w_b * p_b[1], 0.0])


def lever_acceleration(lever, rate, acceleration):
    """The dynamic part at a lever p: alpha x p + omega x (omega x p), all in one frame."""
    return np.cross(acceleration, lever) + np.cross(rate, np.cross(rate, lever))


class AngularAcceleration:
    """The per-axis second-order observer of angular_acceleration.h."""

    def __init__(self, bandwidth_hz):
        self.bandwidth = 2.0 * np.pi * bandwidth_hz
        self.reset()

    def reset(self):
        self.rate = np.zeros(3)
        self.acceleration = np.zeros(3)
        self.primed = False

    def update(self, rate, usable, dt):
        if not self.primed or not dt > 0:
            self.rate = np.array(rate, dtype=float)
            self.acceleration = np.zeros(3)
            self.primed = True
            return
        # The gains stop growing past wn dt = 1/sqrt(2), keeping the loop stable over a gap.
        wn_dt = min(self.bandwidth * dt, 1.0 / np.sqrt(2.0))
        rate_gain = np.sqrt(2.0) * wn_dt
        acceleration_gain = wn_dt * wn_dt / dt
        for i in range(3):
            if not usable[i]:
                # Extrapolating through a saturation would grow the rate without bound.
                self.acceleration[i] = 0.0
                continue
            predicted = self.rate[i] + self.acceleration[i] * dt
            innovation = rate[i] - predicted
            self.rate[i] = predicted + rate_gain * innovation
            self.acceleration[i] += acceleration_gain * innovation


def elbow_sine(wrist, cfg):
    s, out_of_reach = K.elbow_sine_from_wrist(wrist, cfg.upper_arm_m, cfg.forearm_m)
    return float(np.clip(s, -1.0, 1.0)), bool(out_of_reach)


def wrist_in_upper_arm(sine, cfg):
    """w0' of eq 13 via the paper's own construction: Q_t w0 Q_t* (eqs 14-15, DESIGN 2.7)."""
    cosine = np.sqrt(max(0.0, 1.0 - sine * sine))
    lu, lf = cfg.upper_arm_m, cfg.forearm_m
    phi2 = np.arctan2(-lf * cosine, lu + lf * sine)
    q_t = K.zxz_to_quat([np.pi / 2, phi2, 0.0])
    distance = np.hypot(lf * cosine, lu + lf * sine)
    return Q.rotate(q_t, [0.0, 0.0, -distance])


class FilterInverse:
    """Inverse of a first-order output filter held over each sample (see sensor_filter.h)."""

    def __init__(self, corner_hz):
        self.tau = 1.0 / (2 * np.pi * corner_hz) if corner_hz > 0 else 0.0
        self.previous = None

    def apply(self, y, dt):
        y = np.asarray(y, dtype=float)
        if self.tau == 0.0:
            return y
        previous, self.previous = self.previous, y
        if previous is None or not dt > 0:
            return y
        a = np.exp(-dt / self.tau)
        return (y - a * previous) / (1.0 - a)


class GaussNewton:
    """Eqs 18-32 with g0 = [0, 0, +g] (docs/method.md), rows weighted by 1/sigma."""

    def __init__(self, cfg, gravity_weight=None):
        self.cfg = cfg
        if gravity_weight is None:
            gravity_weight = 1.0 / cfg.gn_gravity_sigma_mps2
        self.weights = np.r_[np.full(3, gravity_weight), np.full(3, 1.0 / cfg.gn_wrist_sigma_m)]
        self.g0 = np.array([0.0, 0.0, cfg.gravity_mps2])

    def predict(self, q, w_upper):
        return np.r_[Q.rotate_inverse(q, self.g0), Q.rotate(q, w_upper)]

    def cost(self, q, y, w_upper):
        r = self.weights * (y - self.predict(q, w_upper))
        return 0.5 * float(r @ r)

    def jacobian(self, q, w_upper):
        """J = -dy^/dv at v = 0 (eq 31): [-2 [g^]x ; 2 [w^]x R(Q)]."""
        y_hat = self.predict(q, w_upper)
        return np.vstack([-2.0 * skew(y_hat[:3]), 2.0 * skew(y_hat[3:]) @ Q.matrix(q)])

    def solve(self, q, y, w_upper, iterations):
        """(attitude, cost, information): information is the damped J^T W J of the last
        step, the inverse covariance of the fit's Gibbs vector when W is the noise."""
        q = Q.normalise(q)
        normal = np.zeros((3, 3))
        for _ in range(iterations):
            residual = self.weights * (y - self.predict(q, w_upper))
            jac = self.weights[:, None] * self.jacobian(q, w_upper)
            normal = jac.T @ jac
            normal += self.cfg.gn_damping * np.trace(normal) / 3.0 * np.eye(3)
            v = -np.linalg.solve(normal, jac.T @ residual)
            q = Q.normalise(Q.multiply(q, np.r_[1.0, v]))
            if v @ v < self.cfg.gn_step_tolerance ** 2:
                break
        return q, self.cost(q, y, w_upper), normal

    STARTS = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
                      + [[0.5, sx * 0.5, sy * 0.5, sz * 0.5]
                         for sx in (1, -1) for sy in (1, -1) for sz in (1, -1)], dtype=float)

    def global_fit(self, y, w_upper):
        fits = [self.solve(start, y, w_upper, self.cfg.gn_initial_iterations)
                for start in self.STARTS]
        return min(fits, key=lambda fit: fit[1])[0]


class Ekf:
    """Section 2.6 over x = [Omega, b, Q_s] with docs/method.md."""

    def __init__(self, cfg, q):
        self.cfg = cfg
        self.x = np.r_[np.zeros(6), q]
        self.p = np.diag(np.r_[np.full(3, cfg.initial_rate_var), np.full(3, cfg.initial_bias_var),
                               np.full(4, cfg.initial_quat_var)])

    def predict_rate(self, dt):
        """Omega' = a Omega (a = exp(-dt/tau), docs/method.md), b' = b + walk."""
        cfg = self.cfg
        a = np.exp(-dt / cfg.rate_time_constant_s)
        f = np.eye(10)
        f[:3, :3] *= a
        noise = np.r_[np.full(3, cfg.rate_sigma_radps ** 2 * (1 - a * a)),
                      np.full(3, cfg.bias_walk_radps_rthz ** 2 * dt), np.zeros(4)]
        self.x = f @ self.x
        self.p = f @ self.p @ f.T + np.diag(noise)

    def attitude_transition(self, dt):
        """(x', F) of Q' = Q * exp(Omega dt) (docs/method.md)."""
        rate, q = self.x[:3], self.x[6:]
        dq = Q.exp_rotation(rate * dt)
        f = np.eye(10)
        f[6:, :3] = 0.5 * dt * Q.left_matrix(q)[:, 1:]
        f[6:, 6:] = Q.right_matrix(dq)
        return np.r_[self.x[:6], Q.multiply(q, dq)], f

    def propagate_attitude(self, dt):
        x, f = self.attitude_transition(dt)
        noise = np.r_[np.zeros(6), np.full(4, self.cfg.quat_walk_rthz ** 2 * dt)]
        self.x = x
        self.p = f @ self.p @ f.T + np.diag(noise)

    def _update(self, h, z, r):
        """Linear update z = H x + n (eq 39 rows) in Joseph form."""
        s = h @ self.p @ h.T + r
        gain = np.linalg.solve(s, h @ self.p).T
        self.x = self.x + gain @ (z - h @ self.x)
        i_kh = np.eye(10) - gain @ h
        self.p = i_kh @ self.p @ i_kh.T + gain @ r @ gain.T

    def update_gyro(self, gyro, gyro_usable):
        """xi = Omega + b over the usable axes (rows 1-3 of G)."""
        rows = [i for i in range(3) if gyro_usable[i]]
        if rows:
            h = np.zeros((len(rows), 10))
            for n, i in enumerate(rows):
                h[n, i] = h[n, 3 + i] = 1.0
            r = np.eye(len(rows)) * self.cfg.gyro_sigma_radps ** 2
            self._update(h, np.asarray(gyro)[rows], r)

    def update_attitude(self, attitude):
        """The Gauss-Newton quaternion (rows 4-7 of G), sign-aligned, then renormalised."""
        if attitude @ self.x[6:] < 0:
            attitude = -attitude
        h = np.hstack([np.zeros((4, 6)), np.eye(4)])
        self._update(h, attitude, np.eye(4) * self.cfg.attitude_sigma ** 2)
        self.x[6:] = Q.normalise(self.x[6:])

    def update_attitude_information(self, attitude, information):
        """The fit's rotation relative to the state, v = vec(Q* q), as a 3-row measurement
        with covariance information^-1; h(Q') = vec(Q* Q') is linear in Q' (see ekf.h)."""
        try:
            np.linalg.cholesky(information)
        except np.linalg.LinAlgError:
            return False
        q = self.x[6:].copy()
        relative = Q.multiply(Q.conjugate(q), attitude)
        if relative[0] < 0:
            relative = -relative
        h = np.hstack([np.zeros((3, 6)), Q.left_matrix(Q.conjugate(q))[1:, :]])
        self._update(h, relative[1:], np.linalg.inv(information))
        self.x[6:] = Q.normalise(self.x[6:])
        return True


def posture(qs, sine, hand, previous, gimbal_sine):
    """Eqs 40-41 and the joint angles; previous is the last (qw, theta) or None."""
    theta4 = np.arcsin(sine)
    qe = K.elbow_quat(theta4)
    qw = Q.multiply(Q.conjugate(Q.multiply(qs, qe)), hand)
    if previous is not None and qw @ previous[0] < 0:
        qw = -qw
    prev_theta = None if previous is None else previous[1]
    shoulder, lock_s = K.zxz_from_quat(qs, None if prev_theta is None else prev_theta[0:3])
    wrist, lock_w = K.zxz_from_quat(qw, None if prev_theta is None else prev_theta[4:7])
    theta = np.r_[shoulder, theta4, wrist]
    gimbal_s = lock_s or abs(np.sin(theta[1])) < gimbal_sine
    gimbal_w = lock_w or abs(np.sin(theta[5])) < gimbal_sine
    return qe, qw, theta, gimbal_s, gimbal_w


class Estimator:
    """Mirrors estimator_t / estimator_update()."""

    def __init__(self, cfg=None):
        self.cfg = cfg or Config()
        self.solver = GaussNewton(self.cfg)
        self.gimbal_sine = np.sin(self.cfg.gimbal_flag_rad)
        cfg = self.cfg
        self.accel_a = point_position(cfg.accel_a_m)
        self.accel_b = point_position(cfg.accel_b_m)
        lever = two_point_lever(self.accel_a, self.accel_b)
        # The readings, and so the compensation, are in the board's axes.
        self.lever_board = Q.rotate_inverse(cfg.mount, lever)
        self.lever_length = float(np.linalg.norm(lever))
        self.gravity_variance = cfg.gn_gravity_sigma_mps2 * cfg.gn_gravity_sigma_mps2
        self.mismatch_rate = 1.0 / cfg.mismatch_time_constant_s
        self.mismatch_clip = 3.0 * cfg.mismatch_cost_threshold
        self.reset()

    def reset(self):
        cfg = self.cfg
        self.filters = [FilterInverse(cfg.accel_filter_hz), FilterInverse(cfg.accel_filter_hz),
                        FilterInverse(cfg.gyro_filter_hz)]
        self.ekf = None
        self.previous = None
        self.last = dict(qs=np.r_[1.0, 0, 0, 0], qe=np.r_[1.0, 0, 0, 0], qw=np.r_[1.0, 0, 0, 0],
                         theta=np.zeros(7), bias=np.zeros(3), flags=0)
        self.gyro_was_in_range = np.ones(3, dtype=bool)
        self.pending_dt = 0.0
        self.last_wrist = np.zeros(3)
        self.gate_remaining = 0.0
        self.time_since_start = 0.0
        self.motion = AngularAcceleration(cfg.angular_accel_bandwidth_hz)
        self.mismatch_level = 0.0
        self.mismatch = False

    def _acceptable(self, dt, gyro, acc_a, acc_b, wrist, hand):
        """dt: since the last accepted sample (its own plus any rejected since)."""
        cfg = self.cfg
        values = np.r_[gyro, acc_a, acc_b, wrist, hand]
        if not np.all(np.isfinite(values)):
            return False
        started = self.ekf is not None
        if started and not (np.isfinite(dt) and dt >= MIN_DT_S):
            return False
        reach = np.linalg.norm(wrist - cfg.shoulder_m)
        if not cfg.min_wrist_distance_m <= reach <= \
                cfg.upper_arm_m + cfg.forearm_m + cfg.wrist_reach_margin_m:
            return False
        if started and dt <= cfg.max_gap_s and np.linalg.norm(wrist - self.last_wrist) > \
                cfg.max_wrist_speed_mps * dt + WRIST_SLACK_M:
            return False
        return (np.linalg.norm(acc_a) <= cfg.max_accel_mps2
                and np.linalg.norm(acc_b) <= cfg.max_accel_mps2
                and np.linalg.norm(gyro) <= cfg.max_rate_radps
                and abs(np.linalg.norm(hand) - 1.0) <= cfg.hand_norm_tolerance)

    def _update_mismatch(self, cost, dt):
        """The fit's cost, clipped at 3x the threshold so that an impact's few huge samples do
        not flag a correct session while a slip's lasting residual does; low-passed, with
        hysteresis at half the threshold."""
        cfg = self.cfg
        gain = min(dt * self.mismatch_rate, 1.0)
        clipped = min(cost, self.mismatch_clip)
        self.mismatch_level += (clipped - self.mismatch_level) * gain
        threshold = (0.5 * cfg.mismatch_cost_threshold if self.mismatch
                     else cfg.mismatch_cost_threshold)
        self.mismatch = self.mismatch_level > threshold

    def _output(self, flags):
        out = dict(self.last)
        out['flags'] = flags
        return out

    def update(self, dt, gyro, acc_a, acc_b, wrist, hand, sensor_flags=0):
        cfg = self.cfg
        gyro, acc_a, acc_b = (np.asarray(v, dtype=float) for v in (gyro, acc_a, acc_b))
        wrist, hand = np.asarray(wrist, dtype=float), np.asarray(hand, dtype=float)
        if not self._acceptable(dt + self.pending_dt, gyro, acc_a, acc_b, wrist, hand):
            if self.ekf is not None and np.isfinite(dt) and dt > 0:
                self.pending_dt += dt
            # A rejected sample says nothing against a mismatch: it persists.
            kept = (self.last['flags'] & (FLAG_INITIALISING | FLAG_TRACKING
                                          | FLAG_MODEL_MISMATCH)
                    if self.ekf is not None else FLAG_INITIALISING)
            return self._output(kept | FLAG_INPUT_REJECTED)
        flags = sensor_flags & (FLAG_ACCEL_SATURATED | FLAG_GYRO_SATURATED)
        dt = dt + self.pending_dt
        self.pending_dt = 0.0
        if self.ekf is not None and dt > cfg.max_gap_s:
            self.reset()
            flags |= FLAG_RESTARTED
        # After the restart, which forgets it; the twin has no stale poses
        # (INPUT_POSE_STALE): its wrist is never older.
        self.last_wrist = wrist

        accel_limit = cfg.saturation_fraction * cfg.accel_range_mps2
        gyro_limit = cfg.saturation_fraction * cfg.gyro_range_radps
        if np.any(np.abs(acc_a) >= accel_limit) or np.any(np.abs(acc_b) >= accel_limit):
            flags |= FLAG_ACCEL_SATURATED
        in_range = (np.abs(gyro) < gyro_limit) & \
            np.array([not sensor_flags & bit for bit in INPUT_GYRO_UNUSABLE])
        if not np.all(in_range):
            flags |= FLAG_GYRO_SATURATED
        # The filter inversion uses the previous sample: one more sample out after a bad one.
        gyro_usable = in_range & self.gyro_was_in_range
        self.gyro_was_in_range = in_range

        acc_a = self.filters[0].apply(acc_a, dt)
        acc_b = self.filters[1].apply(acc_b, dt)
        gyro = self.filters[2].apply(gyro, dt)

        wrist = wrist - cfg.shoulder_m
        sine, out_of_reach = elbow_sine(wrist, cfg)
        if out_of_reach:
            flags |= FLAG_WRIST_OUT_OF_REACH
        gravity = two_point_gravity(acc_a, acc_b, -self.accel_a[2], -self.accel_b[2])
        w_upper = Q.rotate_inverse(cfg.mount, wrist_in_upper_arm(sine, cfg))
        solver = self.solver
        if self.lever_length > 0.0:
            # Points off the humeral axis: their common offset feels the arm's rotation. The
            # rate is the gyro less the filter's bias (none before the first fit).
            bias = self.ekf.x[3:6] if self.ekf is not None else np.zeros(3)
            if self.ekf is None:
                # Before the first fit dt is unchecked: each sample starts the motion again.
                self.motion.reset()
            self.motion.update(gyro - bias, gyro_usable, dt)
            gravity = gravity - lever_acceleration(self.lever_board, self.motion.rate,
                                                   self.motion.acceleration)
            # The observer lags an impact's ringing: its error joins the gravity noise, so the
            # fit leans on the wrist then and its cost stays a measure of the model.
            lever_sigma = (LEVER_ALPHA_ERROR * np.linalg.norm(self.motion.acceleration)
                           * self.lever_length)
            solver = GaussNewton(cfg, 1.0 / np.sqrt(self.gravity_variance
                                                    + lever_sigma * lever_sigma))
        y = np.r_[gravity, wrist]
        hand_q = Q.multiply(Q.normalise(hand), cfg.handle_offset)

        gate_condition = bool(flags & FLAG_ACCEL_SATURATED) or \
            abs(np.linalg.norm(gravity) - cfg.gravity_mps2) > cfg.gravity_gate_mps2
        if gate_condition:
            self.gate_remaining = cfg.gate_holdoff_s
        gated = cfg.gate_enabled and (gate_condition or self.gate_remaining > 0)
        if not gate_condition:
            self.gate_remaining = max(0.0, self.gate_remaining - dt)

        if self.ekf is None:
            if gated:
                return self._output(flags | FLAG_INITIALISING | FLAG_GYRO_ONLY)
            q_board = solver.global_fit(y, w_upper)
            self.ekf = Ekf(cfg, q_board)
            qs = Q.multiply(q_board, Q.conjugate(cfg.mount))
            self.time_since_start = 0.0
            self.mismatch_level = 0.0
            self.mismatch = False
            previous = None
        else:
            # The gyro sample drives the attitude over its own interval (see ekf.h).
            self.ekf.predict_rate(dt)
            self.ekf.update_gyro(gyro, gyro_usable)
            self.ekf.propagate_attitude(dt)
            if gated:
                flags |= FLAG_GYRO_ONLY
            else:
                attitude, cost, information = solver.solve(self.ekf.x[6:], y, w_upper,
                                                           cfg.gn_iterations)
                # Held while the gate holds the fit back: a slip does not end at an impact.
                self._update_mismatch(cost, dt)
                if not cfg.attitude_noise_from_fit:
                    self.ekf.update_attitude(attitude)
                elif not self.ekf.update_attitude_information(attitude, information):
                    flags |= FLAG_GYRO_ONLY     # a degenerate fit carries no information
            if flags & FLAG_GYRO_ONLY:
                # The gyro update moved the quaternion; no attitude update renormalised it.
                self.ekf.x[6:] = Q.normalise(self.ekf.x[6:])
            self.time_since_start += dt
            qs = Q.multiply(self.ekf.x[6:], Q.conjugate(cfg.mount))
            previous = self.previous
        qe, qw, theta, gimbal_s, gimbal_w = posture(qs, sine, hand_q, previous, self.gimbal_sine)
        self.previous = (qw, theta)
        flags |= FLAG_INITIALISING if self.time_since_start < cfg.settle_time_s else FLAG_TRACKING
        if self.mismatch:
            flags |= FLAG_MODEL_MISMATCH
        if gimbal_s:
            flags |= FLAG_GIMBAL_THETA2
        if gimbal_w:
            flags |= FLAG_GIMBAL_THETA6
        self.last = dict(qs=qs, qe=qe, qw=qw, theta=theta, bias=self.ekf.x[3:6].copy(),
                         flags=flags)
        return self._output(flags)


SESSION_INPUTS = ['gyro_x', 'gyro_y', 'gyro_z', 'acc_a_x', 'acc_a_y', 'acc_a_z',
                  'acc_b_x', 'acc_b_y', 'acc_b_z', 'wrist_x', 'wrist_y', 'wrist_z',
                  'hand_q0', 'hand_q1', 'hand_q2', 'hand_q3']


POSTURE_OUTPUTS = ['qs0', 'qs1', 'qs2', 'qs3', 'qe0', 'qe1', 'qe2', 'qe3',
                   'qw0', 'qw1', 'qw2', 'qw3', 'theta1', 'theta2', 'theta3', 'theta4',
                   'theta5', 'theta6', 'theta7', 'bias_x', 'bias_y', 'bias_z']


def run(columns, cfg=None):
    """Runs a session (dict of columns) through the twin; returns posture columns."""
    est = Estimator(cfg)
    t = np.asarray(columns['t'], dtype=float)
    data = np.column_stack([columns[name] for name in SESSION_INPUTS])
    stacked = np.zeros((len(t), len(POSTURE_OUTPUTS)))
    flags = np.zeros(len(t), dtype=np.int64)
    for k, row in enumerate(data):
        dt = 0.0 if k == 0 else t[k] - t[k - 1]
        o = est.update(dt, row[0:3], row[3:6], row[6:9], row[9:12], row[12:16])
        stacked[k] = np.r_[o['qs'], o['qe'], o['qw'], o['theta'], o['bias']]
        flags[k] = o['flags']
    out = {name: stacked[:, i] for i, name in enumerate(POSTURE_OUTPUTS)}
    out['t'] = t
    out['flags'] = flags
    return out
