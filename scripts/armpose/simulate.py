"""Seeded simulator of an armpose session (docs/method.md, docs/host-simulator.md).

The arm follows analytic joint-space trajectories, so every quantity is exact at any instant:
Q_s = T(theta1..3); the body rate is the analytic zxz rate and its analytic derivative; the
accelerometer points' accelerations follow from them in closed form (below). The analog front
end (clipping, noise, first-order output filters) runs at INTERNAL_RATE_HZ and is sampled at
OUTPUT_RATE_HZ; the ADC converts a burst of `oversample` conversions at each sample instant and
writes their sum. The SI columns are `decode()` of those sums, so a session is one consistent
measurement. Rows: t = k / 1000 for k = 0 .. duration * 1000, i.e. duration * 1000 + 1 rows.

    python -m armpose.simulate --scenario wall --duration 20 --seed 1 --output wall.csv

A real patient's mounting (every default is the reference board, whose output is unchanged):

- Frames. Robot base frame: the robot's origin, the axes of the shoulder frame (z up, no
  rotation between the two). Upper arm: v_base = R(Q_s) v_arm, z along the humerus towards the
  shoulder, x-z the elbow plane. Board: v_arm = R(mount) v_board (mount a unit quaternion,
  scalar first, default identity).
- Shoulder centre in the robot frame: c(t) = shoulder + A (1 - cos theta2) u, with
  A = shoulder_motion_m (default 0; the lift with the arm horizontal, 2 A overhead),
  u = (0, -1, 2) / sqrt(5) (up, and medially: +y is lateral), theta2's cosine being that of
  the humeral elevation from hanging.
- The robot reports wrist = c(t) + R(Q_s) w0'(theta4), w0' = (l_f cos theta4, 0,
  -l_u - l_f sin theta4); its hand quaternion is unchanged.
- Points A, B at p (upper-arm coordinates, default (0, 0, -0.10) and (0, 0, -0.22)); omega
  the body rate (upper-arm axes), alpha = d omega / dt. Specific force in upper-arm axes:
  f_arm = R(Q_s)^T (c'' - g_vec) + alpha x p + omega x (omega x p) [+ 2 omega x p' + p''
  while the board slips], g_vec = (0, 0, -9.81). (For fixed on-axis points the same is
  computed as R(Q_s)^T (d a_axis + c'' - g_vec), a_axis = d2/dt2 R(Q_s)(0, 0, -1).)
- Readings are the board's: gyro = R(mount)^T (omega + s' r) + bias (bias per chip, board
  axes), f_board = R(mount)^T f_arm at each point; chip 1 of a point reads board x and y,
  chip 2 board z and x again (ACCEL_SOURCE); the gyros board x, y, z.
- Slip (slip_time t_s, slip_rotation r: rotation vector in upper-arm axes, slip_duration T):
  s(t) is the minimum-jerk step 0 -> 1 over [t_s, t_s + T]; mount(t) = exp(s r) * mount and
  p(t) = pivot + R(exp(s r)) (p - pivot), pivot by default on the humeral axis half-way
  between A and B (a strap turning about the arm), so the board is one rigid body.
- Truth columns: true_qs (Q_s), true_gyro_* = R(mount)^T (omega + s' r) and true_acc_* =
  f_board (the reading without bias, noise, clipping, filter and ADC), true_bias_* (board
  axes), true_wrist_* (robot frame, with c(t)); with a shoulder motion true_shoulder_* = c(t);
  with a slip true_mount_q0..3 = mount(t).
- Comment lines: a `truth:` line whenever the mounting is not the reference one (upper_arm,
  forearm, shoulder, mount, accel_a_pos, accel_b_pos, and shoulder_motion_m when set), a
  `slip:` line (t_s, duration_s, rotation_deg, pivot, mount_after, accel_a_pos_after,
  accel_b_pos_after) and a `trajectory:` line for a rest start, all key=value with exact
  numbers; truth_parameters() reads them back.
- rest_start_s: the arm first hangs (theta2 = REST_ELEVATION_DEG, the other joints at the
  scenario's start posture) that long, rises in its plane, then the scenario follows, later
  by the end of the rise (build_trajectory).
"""
import argparse
import copy
import math
import sys
import time

import numpy as np

from . import kinematics
from . import quat as Q
from . import session

GRAVITY = 9.81
INTERNAL_RATE_HZ = 10_000
OUTPUT_RATE_HZ = 1_000
SUBSTEPS = INTERNAL_RATE_HZ // OUTPUT_RATE_HZ
# Run the front end this long before t = 0 so its noise and filters are stationary at t = 0.
PRE_ROLL_S = 0.05

# Human ranges (deg) that keep clear of the zxz singularities (theta2 = 0, theta6 = 0) and of
# full elbow extension (theta4 = 90 deg), where eq 12 is ill-conditioned.
JOINT_RANGES_DEG = np.array([[-30, 60], [25, 80], [-40, 40], [-50, 40],
                             [-30, 30], [25, 70], [-30, 30]], dtype=float)
# Targets are drawn this far inside the ranges: wall overshoot and ringing then stay inside.
TARGET_MARGIN_DEG = 5.0
INITIAL_HOLD_S = 0.5

SCENARIOS = ('slow', 'fast', 'wall', 'static')

# Reference board (docs/method.md).
UPPER_ARM_M, FOREARM_M, ACCEL_A_M, ACCEL_B_M = 0.30, 0.27, 0.10, 0.22

ACCEL_RANGE_G = 1.7
ACCEL_NOISE_G_RTHZ = 110e-6
ACCEL_FILTER_HZ = 50.0
SUPPLY_V = 5.0                       # accelerometers are ratiometric to it: Vs/5 per g

GYRO_RANGE_DPS = 150.0
GYRO_NOISE_DPS_RTHZ = 0.05
GYRO_FILTER_HZ = 40.0
GYRO_SENSITIVITY_V_PER_DPS = 12.5e-3
GYRO_REF_V = 2.5
GYRO_REF_OFFSET_V = 5e-3             # per-chip REF offset, uniform in +-
GYRO_REF_NOISE_V_RTHZ = 20e-6        # REF pin noise, band-limited like the rate output
GYRO_BIAS_RAD_S = 0.03               # constant rate bias per axis, uniform in +-

ADC_BITS = 12
ADC_VREF_V = 3.3
ADC_DIVIDER = 2.0 / 3.0              # every 5 V signal is divided 2:3 before the 3.3 V ADC
ADC_NOISE_LSB = 0.5                  # rms, per conversion
ADC_FULL_SCALE = 2 ** ADC_BITS

WRIST_NOISE_M = 1e-4
HAND_NOISE_RAD = np.deg2rad(0.05)

# A real patient's mounting; the module docstring states the conventions.
IDENTITY = (1.0, 0.0, 0.0, 0.0)
# Beyond this from the robot's origin no hand reaches the robot's handle.
SHOULDER_LIMIT_M = 1.0
MOUNT_NORM_TOLERANCE = 1e-6
# Skin, strap and board together put a point at most this far off the humeral axis.
OFF_AXIS_LIMIT_M = 0.10
SHOULDER_MOTION_LIMIT_M = 0.05
# Base frame: +x is where the forearm points at theta = 0 (forward), and at theta1 = 0 the
# humerus elevates towards +y, i.e. +y is lateral; the clavicle lifts the shoulder centre
# mostly upwards and a little medially.
SHOULDER_MOTION_DIRECTION = np.array([0.0, -1.0, 2.0]) / np.sqrt(5.0)
SLIP_DURATION_S = 0.2
SLIP_LIMIT_DEG = 90.0
# The hanging arm of a rest start: a few degrees off the vertical, so the true theta1 (the
# plane the arm then rises in) is defined, yet inside the region where theta1 and theta3
# alone are ill-conditioned.
REST_ELEVATION_DEG = 3.0
REST_RISE_MIN_S = 1.0
REST_RISE_MAX_RATE = 1.0             # rad/s, the slow scenario's upper bound

ACCEL_CHANNELS = ['acc_a_x', 'acc_a_y', 'acc_a_z', 'acc_a_x2',
                  'acc_b_x', 'acc_b_y', 'acc_b_z', 'acc_b_x2']
GYRO_CHANNELS = ['gyro_x', 'gyro_y', 'gyro_z']
GYRO_REF_CHANNELS = ['gyro_ref_x', 'gyro_ref_y', 'gyro_ref_z']
ADC_COLUMNS = ['adc_' + name for name in ACCEL_CHANNELS + GYRO_CHANNELS + GYRO_REF_CHANNELS]
# Which specific-force component (point, axis) each accelerometer channel sees.
ACCEL_SOURCE = [(0, 0), (0, 1), (0, 2), (0, 0), (1, 0), (1, 1), (1, 2), (1, 0)]

XYZ = ('x', 'y', 'z')


# ---------------------------------------------------------------------------------------------
# Trajectories

def _min_jerk(x):
    """Minimum-jerk step 0 -> 1 on x in [0, 1] and its first two derivatives in x."""
    x = np.clip(x, 0.0, 1.0)
    x2 = x * x
    return (x2 * x * (10.0 - 15.0 * x + 6.0 * x2),
            x2 * (30.0 - 60.0 * x + 30.0 * x2),
            x * (60.0 - 180.0 * x + 120.0 * x2))


def _min_jerk_integral(x):
    """Integral of the minimum-jerk step from 0 to x (x in [0, 1])."""
    x = np.clip(x, 0.0, 1.0)
    return x ** 4 * (2.5 - 3.0 * x + x * x)


class Reach:
    """Minimum-jerk move from `start` to `end` over `duration` seconds from `t0`."""

    def __init__(self, t0, start, end, duration):
        self.t0, self.start, self.end, self.duration = t0, start, end, duration
        self.t_end = t0 + duration

    def evaluate(self, t):
        s, ds, dds = _min_jerk((t - self.t0) / self.duration)
        delta = self.end - self.start
        return (self.start + s[:, None] * delta,
                (ds / self.duration)[:, None] * delta,
                (dds / self.duration ** 2)[:, None] * delta)


class WallReach:
    """A reach stopped by a stiff wall.

    The approach is the first half of a minimum-jerk move to start + 2 * delta, so it hits the
    wall (start + delta) at peak speed with zero acceleration; the speed then falls to zero along
    a minimum-jerk velocity profile over `stop` seconds (C2 throughout, so the accelerations
    are finite). The path parameter s runs 0 -> 1 at the wall -> 1 + v * stop / 2 at rest.
    """

    def __init__(self, t0, start, delta, approach, stop):
        self.t0, self.start, self.delta = t0, start, delta
        self.approach, self.stop = approach, stop
        self.t_hit = t0 + approach
        self.t_end = self.t_hit + stop
        self.speed = 1.875 / approach            # ds/dt at the wall: 2 * 15/8 / (2 * approach)
        self.end = start + delta * (1.0 + 0.5 * self.speed * stop)

    def path(self, t):
        tau = t - self.t0
        full = 2.0 * self.approach
        s, ds, dds = _min_jerk(tau / full)
        s, ds, dds = 2.0 * s, 2.0 * ds / full, 2.0 * dds / full ** 2
        after = tau >= self.approach
        y = (tau[after] - self.approach) / self.stop
        m, dm, _ = _min_jerk(y)
        v = self.speed
        s[after] = 1.0 + v * (np.minimum(y, 1.0) - _min_jerk_integral(y)) * self.stop
        ds[after] = v * (1.0 - m)
        dds[after] = -v * dm / self.stop
        return s, ds, dds

    def evaluate(self, t):
        s, ds, dds = self.path(t)
        return (self.start + s[:, None] * self.delta, ds[:, None] * self.delta,
                dds[:, None] * self.delta)


class Ringing:
    """Decaying oscillation A * dir * h(tau / onset) * exp(-tau / decay) * sin(2 pi f tau).

    h is a minimum-jerk onset so that position, rate and acceleration start from zero (a bare
    sine would start with a rate step, i.e. an infinite acceleration).
    """

    def __init__(self, t_hit, direction, amplitude, frequency, decay, onset):
        self.t_hit, self.direction, self.amplitude = t_hit, direction, amplitude
        self.frequency, self.decay, self.onset = frequency, decay, onset

    def evaluate(self, t):
        tau = t - self.t_hit
        w, k = 2.0 * np.pi * self.frequency, 1.0 / self.decay
        envelope = np.exp(-k * tau)
        sin, cos = np.sin(w * tau), np.cos(w * tau)
        e = envelope * sin
        de = envelope * (w * cos - k * sin)
        dde = envelope * ((k * k - w * w) * sin - 2.0 * k * w * cos)
        h, dh, ddh = _min_jerk(tau / self.onset)
        dh, ddh = dh / self.onset, ddh / self.onset ** 2
        scale = self.amplitude * self.direction
        return ((h * e)[:, None] * scale, (dh * e + h * de)[:, None] * scale,
                (ddh * e + 2.0 * dh * de + h * dde)[:, None] * scale)


class Trajectory:
    """Joint angles (rad) as analytic functions of time.

    Holds the start posture, then each segment in turn (holding its end posture until the next
    one starts); impact ringings are added on top. `impacts` lists the Ringing objects.
    """

    def __init__(self, start, segments, impacts):
        self.start, self.segments, self.impacts = start, segments, impacts

    def evaluate(self, t):
        """theta, d theta / dt, d2 theta / dt2, each (len(t), 7); t must be sorted."""
        t = np.asarray(t, dtype=float)
        theta = np.tile(self.start, (t.size, 1))
        rate, acceleration = np.zeros_like(theta), np.zeros_like(theta)
        starts = [segment.t0 for segment in self.segments] + [np.inf]
        for segment, t_next in zip(self.segments, starts[1:]):
            lo, hi = np.searchsorted(t, [segment.t0, t_next])
            if hi > lo:
                theta[lo:hi], rate[lo:hi], acceleration[lo:hi] = segment.evaluate(t[lo:hi])
        for ringing in self.impacts:
            lo = np.searchsorted(t, ringing.t_hit)
            p, v, a = ringing.evaluate(t[lo:])
            theta[lo:] += p
            rate[lo:] += v
            acceleration[lo:] += a
        return theta, rate, acceleration


def body_rate(theta, rate):
    """Upper-arm body rate Omega_b (rad/s) of Q_s = qz(t1) qx(t2) qz(t3), shape (..., 3)."""
    s2, c2 = np.sin(theta[..., 1]), np.cos(theta[..., 1])
    s3, c3 = np.sin(theta[..., 2]), np.cos(theta[..., 2])
    d1, d2, d3 = rate[..., 0], rate[..., 1], rate[..., 2]
    # Columns: R(qx qz)^T e_z for theta1, R(qz(theta3))^T e_x for theta2, e_z for theta3.
    return np.stack([d1 * s2 * s3 + d2 * c3, d1 * s2 * c3 - d2 * s3, d1 * c2 + d3], axis=-1)


def humeral_axis_acceleration(theta, rate, acceleration):
    """Base-frame acceleration of the point 1 m down the humeral axis, R(Q_s)[0, 0, -1].

    That point is (-s1 s2, c1 s2, -c2); its x-y part is s2 * exp(i theta1) in the complex plane
    (y + i(-x)), which makes the second derivative short and exact.
    """
    t1, t2 = theta[..., 0], theta[..., 1]
    d1, d2 = rate[..., 0], rate[..., 1]
    a1, a2 = acceleration[..., 0], acceleration[..., 1]
    s2, c2 = np.sin(t2), np.cos(t2)
    ds2 = c2 * d2
    dds2 = -s2 * d2 * d2 + c2 * a2
    z = np.exp(1j * t1) * (dds2 - s2 * d1 * d1 + 1j * (2.0 * ds2 * d1 + s2 * a1))
    return np.stack([-z.imag, z.real, c2 * d2 * d2 + s2 * a2], axis=-1)


def specific_force(qs, axis_acceleration, distance, shoulder_acceleration=None):
    """f = R(Q_s)^T (a - g_vec) at `distance` down the humeral axis, g_vec = [0, 0, -g].

    shoulder_acceleration: the base-frame acceleration of a moving shoulder centre, if any.
    """
    base = distance * axis_acceleration
    if shoulder_acceleration is not None:
        base = base + shoulder_acceleration
    base[..., 2] += GRAVITY
    return Q.rotate_inverse(qs, base)


def body_rate_derivative(theta, rate, acceleration):
    """d Omega_b / dt (rad/s^2) of body_rate, in upper-arm axes, shape (..., 3).

    Omega_b is expressed in the rotating frame, yet its derivative is the angular
    acceleration there too (Omega x Omega = 0), so this is the alpha of a point's
    tangential term.
    """
    s2, c2 = np.sin(theta[..., 1]), np.cos(theta[..., 1])
    s3, c3 = np.sin(theta[..., 2]), np.cos(theta[..., 2])
    d1, d2, d3 = rate[..., 0], rate[..., 1], rate[..., 2]
    a1, a2, a3 = acceleration[..., 0], acceleration[..., 1], acceleration[..., 2]
    return np.stack([a1 * s2 * s3 + d1 * d2 * c2 * s3 + d1 * d3 * s2 * c3 + a2 * c3 - d2 * d3 * s3,
                     a1 * s2 * c3 + d1 * d2 * c2 * c3 - d1 * d3 * s2 * s3 - a2 * s3 - d2 * d3 * c3,
                     a1 * c2 - d1 * d2 * s2 + a3], axis=-1)


def relative_point_acceleration(omega, alpha, position, velocity=None, acceleration=None):
    """R(Q_s)^T d2/dt2 (R(Q_s) p) for a point p in upper-arm coordinates (shoulder fixed).

    alpha x p + omega x (omega x p), plus the Coriolis and relative terms
    2 omega x p' + p'' when the point moves on the arm (a board slipping); omega, alpha are
    the body rate and its derivative in upper-arm axes.
    """
    p = np.broadcast_to(np.asarray(position, dtype=float), np.shape(omega))
    result = np.cross(alpha, p) + np.cross(omega, np.cross(omega, p))
    if velocity is not None:
        result = result + 2.0 * np.cross(omega, velocity)
    if acceleration is not None:
        result = result + acceleration
    return result


def point_specific_force(qs, omega, alpha, position, velocity=None, acceleration=None,
                         shoulder_acceleration=None):
    """Specific force (upper-arm axes) at a point anywhere on the upper arm.

    f = R^T (a_shoulder - g_vec) + R^T d2/dt2 (R p): the base-frame acceleration of the point
    taken back into the arm frame, with the rotation's part written in body rates so that no
    rotation of large accelerations back and forth is needed.
    """
    base = np.zeros(np.shape(omega)) if shoulder_acceleration is None \
        else np.array(shoulder_acceleration, dtype=float)
    base[..., 2] += GRAVITY
    return Q.rotate_inverse(qs, base) + relative_point_acceleration(omega, alpha, position,
                                                                    velocity, acceleration)


def shoulder_motion(theta, rate, acceleration, amplitude, direction=SHOULDER_MOTION_DIRECTION):
    """Displacement of the shoulder centre by the clavicle, and its first two derivatives.

    amplitude * (1 - cos(elevation)) * direction, where the humeral elevation from hanging is
    the angle of R(Q_s)[0, 0, -1] from straight down, whose cosine is cos(theta2): zero and
    flat with the arm hanging, `amplitude` with the arm horizontal, smooth in the attitude on
    either zxz branch.
    """
    s2, c2 = np.sin(theta[..., 1]), np.cos(theta[..., 1])
    d2, a2 = rate[..., 1], acceleration[..., 1]
    u = amplitude * np.asarray(direction, dtype=float)
    return ((1.0 - c2)[..., None] * u, (s2 * d2)[..., None] * u,
            (c2 * d2 * d2 + s2 * a2)[..., None] * u)


def _target_bounds():
    ranges = np.deg2rad(JOINT_RANGES_DEG)
    margin = np.deg2rad(TARGET_MARGIN_DEG)
    return ranges[:, 0] + margin, ranges[:, 1] - margin


def _peak_body_rate(segment, samples=41):
    t = np.linspace(segment.t0, segment.t_end, samples)
    theta, rate, _ = segment.evaluate(t)
    return float(np.max(np.linalg.norm(body_rate(theta, rate), axis=-1)))


def _free_reach(rng, t0, start, low, high, durations, max_rates):
    """Reach toward a random target, shortened along the way until its peak rate is allowed."""
    target = rng.uniform(low, high)
    duration = rng.uniform(*durations)
    max_rate = rng.uniform(*max_rates)
    scale = 1.0
    reach = Reach(t0, start, target, duration)
    for _ in range(8):
        peak = _peak_body_rate(reach)
        if peak <= max_rate:
            break
        scale *= 0.98 * max_rate / peak
        reach = Reach(t0, start, start + scale * (target - start), duration)
    return reach


def _impact_peaks(reach, ringing):
    """Peak |f_B| (g, reference board) and peak per-axis body rate (rad/s) around an impact."""
    t = np.arange(reach.t_hit - 0.01, reach.t_hit + 0.25, 1.0 / INTERNAL_RATE_HZ)
    theta, rate, acceleration = Trajectory(reach.start, [reach], [ringing]).evaluate(t)
    qs = kinematics.zxz_to_quat(theta[:, :3])
    force = specific_force(qs, humeral_axis_acceleration(theta, rate, acceleration), ACCEL_B_M)
    return (float(np.max(np.linalg.norm(force, axis=-1))) / GRAVITY,
            float(np.max(np.abs(body_rate(theta, rate)))))


def _wall_reach(rng, t0, start, low, high, approaches, impact_rates, stops,
                peak_force_g=(4.5, 7.5), max_axis_rate=2.5):
    """Reach that hits the wall at a drawn body rate, plus the ringing it excites.

    Stop and ringing add up in ways that are tedious to predict, so whole impacts are drawn
    until the peak specific force at B lies in peak_force_g and no gyro axis exceeds
    max_axis_rate (most draws pass); failing that, the draw closest to the band is kept.
    """
    best, best_miss = None, np.inf
    for _ in range(200):
        approach = rng.uniform(*approaches)
        impact_rate = rng.uniform(*impact_rates)
        stop = rng.uniform(*stops)
        speed = 1.875 / approach
        direction = rng.uniform(low, high) - start
        # Body rate at the wall is |J(theta_wall) delta| * speed: shorten delta until it
        # matches (J depends on the wall posture, hence the few fixed-point passes).
        scale = 1.0
        for _ in range(4):
            per_unit = np.linalg.norm(body_rate(start + scale * direction, direction))
            scale = impact_rate / (per_unit * speed) if per_unit > 0 else np.inf
        if scale > 1.0:
            continue          # the target is too close to reach the drawn impact rate
        delta = scale * direction
        reach = WallReach(t0, start, delta, approach, stop)
        # The upper arm rings: only the shoulder joints, normalised to an upper-arm rotation
        # amplitude (rad) independent of how the move was split between the joints.
        shoulder = np.concatenate([delta[:3], np.zeros(4)])
        per_rad = np.linalg.norm(body_rate(start + delta, shoulder))
        ringing = Ringing(reach.t_hit, shoulder / per_rad,
                          amplitude=np.deg2rad(rng.uniform(0.5, 1.5)),
                          frequency=rng.uniform(10.0, 16.0),
                          decay=rng.uniform(0.10, 0.20), onset=stop)
        force_g, axis_rate = _impact_peaks(reach, ringing)
        miss = (max(0.0, peak_force_g[0] - force_g, force_g - peak_force_g[1])
                + max(0.0, axis_rate - max_axis_rate))
        if miss < best_miss:
            best, best_miss = (reach, ringing), miss
        if miss == 0.0:
            break
    if best is None:
        raise RuntimeError('no reachable wall target found')
    return best


def _shifted(motion, dt):
    """A copy of a Reach, WallReach or Ringing that happens dt seconds later."""
    moved = copy.copy(motion)
    for name in ('t0', 't_end', 't_hit'):
        if hasattr(moved, name):
            setattr(moved, name, getattr(moved, name) + dt)
    return moved


def rest_rise(start, rest_start_s, rest_elevation_deg=REST_ELEVATION_DEG):
    """The rise of a rest start: from `start` with theta2 at the rest elevation to `start`.

    Only theta2 moves, so the arm rises in the plane theta1 it later moves from, at a peak
    body rate of at most REST_RISE_MAX_RATE (|Omega_b| = |theta2'| here).
    """
    rest = np.array(start, dtype=float)
    rest[1] = np.deg2rad(rest_elevation_deg)
    unit = Reach(rest_start_s, rest, start, 1.0)
    duration = max(REST_RISE_MIN_S, _peak_body_rate(unit) / REST_RISE_MAX_RATE)
    return Reach(rest_start_s, rest, start, duration)


def build_trajectory(scenario, duration_s, seed, rest_start_s=0.0,
                     rest_elevation_deg=REST_ELEVATION_DEG):
    """Trajectory of a scenario; `seed` is an int or a numpy SeedSequence.

    rest_start_s > 0: the arm first hangs at rest_elevation_deg (theta2; every other joint at
    the scenario's start posture) for rest_start_s, rises (rest_rise), then the scenario's
    own trajectory follows, all of it later by the end of the rise. Its random draws are the
    same as without the rest, so the moves are the same moves, shifted.

    All start with a 0.5 s hold at a random posture, then reach between random targets:
    slow: 1.5-2.5 s reaches, peak body rate 0.6-1.0 rad/s, 0.2-0.6 s pauses;
    fast: 0.4-0.7 s reaches, peak 1.6-2.2 rad/s, 0.1-0.3 s pauses;
    wall: alternately a wall hit (0.3-0.5 s approach, 1.0-1.6 rad/s at the wall, 10-20 ms stop,
    ringing 0.5-1.5 deg, 10-16 Hz, decay 0.1-0.2 s, 4.5-7.5 g at B) and a 0.4-0.7 s return;
    static: the arm never moves.
    """
    if scenario not in SCENARIOS:
        raise ValueError(f'unknown scenario {scenario!r}; choose from {", ".join(SCENARIOS)}')
    if not (np.isfinite(rest_start_s) and rest_start_s >= 0.0):
        raise ValueError(f'rest_start_s must be a finite number >= 0, got {rest_start_s!r}')
    if rest_start_s > 0.0:
        scenario_only = build_trajectory(scenario, max(duration_s - rest_start_s, 0.0), seed)
        rise = rest_rise(scenario_only.start, rest_start_s, rest_elevation_deg)
        return Trajectory(rise.start, [rise] + [_shifted(s, rise.t_end)
                                                for s in scenario_only.segments],
                          [_shifted(r, rise.t_end) for r in scenario_only.impacts])
    rng = np.random.default_rng(seed)
    low, high = _target_bounds()
    start = rng.uniform(low, high)
    segments, impacts = [], []
    if scenario == 'static':
        return Trajectory(start, segments, impacts)
    t, posture, hit_next = INITIAL_HOLD_S, start, True
    while t < duration_s:
        if scenario == 'slow':
            segment = _free_reach(rng, t, posture, low, high, (1.5, 2.5), (0.6, 1.0))
            pause = rng.uniform(0.2, 0.6)
        elif scenario == 'fast':
            segment = _free_reach(rng, t, posture, low, high, (0.4, 0.7), (1.6, 2.2))
            pause = rng.uniform(0.1, 0.3)
        elif hit_next:
            segment, ringing = _wall_reach(rng, t, posture, low, high, (0.3, 0.5),
                                           (1.0, 1.6), (0.010, 0.020))
            impacts.append(ringing)
            # Long enough for the ringing to be seen before the arm moves off the wall.
            pause = rng.uniform(0.5, 0.8)
        else:
            segment = _free_reach(rng, t, posture, low, high, (0.4, 0.7), (1.2, 1.8))
            pause = rng.uniform(0.1, 0.3)
        hit_next = not hit_next
        segments.append(segment)
        posture = segment.end
        t = segment.t_end + pause
    return Trajectory(start, segments, impacts)


# ---------------------------------------------------------------------------------------------
# Front end: sensors, filters, ADC

def first_order_lowpass(x, cutoff_hz, rate_hz, initial):
    """Exact response of y' = (x - y) / tau to x linear between samples, along axis 0.

    `initial` is the state before x[0] (and the input then). The recursion
    y[n] = a y[n-1] + u[n] is solved in blocks with one matrix product each, which keeps it
    exact and vectorised; only the block carries are sequential.
    """
    x = np.asarray(x, dtype=float)
    h = 2.0 * np.pi * cutoff_hz / rate_hz
    a = np.exp(-h)
    b_now, b_before = 1.0 - (1.0 - a) / h, (1.0 - a) / h - a
    initial = np.broadcast_to(np.asarray(initial, dtype=float), x.shape[1:])
    previous = np.concatenate([initial[None], x[:-1]], axis=0)
    u = b_now * x + b_before * previous
    block = 64
    blocks = -(-len(u) // block)
    padded = np.zeros((blocks * block,) + u.shape[1:])
    padded[:len(u)] = u
    lags = np.arange(block)[:, None] - np.arange(block)[None, :]
    kernel = np.where(lags >= 0, a ** np.maximum(lags, 0), 0.0)
    shaped = padded.reshape((blocks, block, -1))
    particular = np.matmul(kernel, shaped)
    carry_gain = (a ** np.arange(1, block + 1))[:, None]
    state = initial.reshape(-1).copy()
    for index in range(blocks):
        particular[index] += carry_gain * state
        state = particular[index, -1]
    return particular.reshape((blocks * block,) + u.shape[1:])[:len(u)]


def accel_volts(specific_force_m_s2, supply_v=SUPPLY_V):
    """ADXL203 output: zero g at Vs/2, Vs/5 per g (1000 mV/g at 5 V)."""
    return 0.5 * supply_v + (supply_v / 5.0) * np.asarray(specific_force_m_s2) / GRAVITY


def gyro_volts(rate_rad_s, ref_v=GYRO_REF_V):
    """ADXRS150 output: the null tracks its own REF pin, V = V_ref (1 + S omega / 2.5 V)."""
    rate_dps = np.rad2deg(np.asarray(rate_rad_s))
    return ref_v * (1.0 + GYRO_SENSITIVITY_V_PER_DPS * rate_dps / GYRO_REF_V)


def adc_convert(sensor_volts, oversample, rng=None, noise_lsb=ADC_NOISE_LSB, quantise=True):
    """Sum of `oversample` conversions of each sensor voltage (through the 2:3 divider).

    Quantised: code = clip(floor(V_adc / Vref * 4096 + noise), 0, 4095), summed (int64).
    Unquantised: the float that `decode` maps back to the voltage exactly, for ideal runs.
    """
    full = np.asarray(sensor_volts, dtype=float) * ADC_DIVIDER / ADC_VREF_V * ADC_FULL_SCALE
    if not quantise:
        return oversample * (full - 0.5)
    shape = full.shape + (oversample,)
    noise = rng.normal(0.0, noise_lsb, shape) if rng is not None and noise_lsb > 0 else 0.0
    codes = np.clip(np.floor(np.broadcast_to(full[..., None], shape) + noise),
                    0, ADC_FULL_SCALE - 1)
    return codes.sum(axis=-1).astype(np.int64)


def counts_to_sensor_volts(count_sum, oversample):
    """Sensor voltage from a sum of codes; +0.5 undoes the floor's half-LSB bias."""
    mean_code = np.asarray(count_sum, dtype=float) / oversample
    return (mean_code + 0.5) * ADC_VREF_V / ADC_FULL_SCALE / ADC_DIVIDER


def decode(adc, oversample, supply_v=SUPPLY_V):
    """SI session columns from ADC sums with nominal calibration (the firmware's decode).

    adc maps the ADC_COLUMNS names to count sums. Accelerations (m/s^2): (V - Vs/2) / (Vs/5) * g,
    x = mean of the two x chips. Rates (rad/s): (2.5 V / S) ((m_rate + 0.5) / (m_ref + 0.5) - 1),
    where the divider and the ADC reference cancel in the ratio.
    """
    def acceleration(name):
        volts = counts_to_sensor_volts(adc['adc_' + name], oversample)
        return (volts - 0.5 * supply_v) / (supply_v / 5.0) * GRAVITY

    columns = {}
    for point in ('a', 'b'):
        columns[f'acc_{point}_x'] = 0.5 * (acceleration(f'acc_{point}_x')
                                           + acceleration(f'acc_{point}_x2'))
        columns[f'acc_{point}_y'] = acceleration(f'acc_{point}_y')
        columns[f'acc_{point}_z'] = acceleration(f'acc_{point}_z')
    for axis in XYZ:
        rate = np.asarray(adc[f'adc_gyro_{axis}'], dtype=float) / oversample + 0.5
        ref = np.asarray(adc[f'adc_gyro_ref_{axis}'], dtype=float) / oversample + 0.5
        rate_dps = (GYRO_REF_V / GYRO_SENSITIVITY_V_PER_DPS) * (rate / ref - 1.0)
        columns[f'gyro_{axis}'] = np.deg2rad(rate_dps)
    return columns


def encode(acc_a, acc_b, gyro, oversample=4, gyro_ref_v=GYRO_REF_V, rng=None,
           noise_lsb=ADC_NOISE_LSB, quantise=True):
    """ADC sums of an ideal, noiseless, unfiltered front end (inverse of `decode`).

    acc_a, acc_b: specific force (..., 3) in m/s^2; gyro (..., 3) in rad/s; gyro_ref_v: the REF
    pin voltage of each gyro (scalar or (..., 3)). Meant for tests and golden vectors.
    """
    acc = [np.asarray(acc_a, dtype=float), np.asarray(acc_b, dtype=float)]
    ref_v = np.broadcast_to(np.asarray(gyro_ref_v, dtype=float), np.shape(gyro))
    volts = [accel_volts(acc[p][..., axis]) for p, axis in ACCEL_SOURCE]
    volts += [gyro_volts(np.asarray(gyro)[..., i], ref_v[..., i]) for i in range(3)]
    volts += [ref_v[..., i] for i in range(3)]
    counts = adc_convert(np.stack(volts, axis=-1), oversample, rng, noise_lsb, quantise)
    return {name: counts[..., i] for i, name in enumerate(ADC_COLUMNS)}


# ---------------------------------------------------------------------------------------------
# The simulator

def _streams(seed):
    """Independent random streams: trajectory, sensor parameters, sensor noise, ADC, robot."""
    return np.random.SeedSequence(seed).spawn(5)


def session_trajectory(scenario, duration_s, seed, rest_start_s=0.0,
                       rest_elevation_deg=REST_ELEVATION_DEG):
    """The trajectory that simulate(scenario, duration_s, seed, ...) follows."""
    return build_trajectory(scenario, duration_s, _streams(seed)[0], rest_start_s,
                            rest_elevation_deg)


def _format(values):
    return ','.join(f'{v:.9g}' for v in np.ravel(values))


def _exact(values):
    """Comma-separated shortest round-trip text of each value: the truth reads back exactly."""
    return ','.join(repr(float(v)) for v in np.ravel(values))


# ---------------------------------------------------------------------------------------------
# A real patient's mounting

class Slip:
    """The board turning on the arm by `rotation` (rad, rotation vector in upper-arm axes)
    about `pivot` (upper-arm coordinates), along a minimum-jerk profile s(t) from t_s to
    t_s + duration_s: mount(t) = exp(s(t) rotation) * mount, each point
    p(t) = pivot + R(exp(s(t) rotation)) (p - pivot)."""

    def __init__(self, t_s, duration_s, rotation, pivot):
        self.t_s, self.duration_s = float(t_s), float(duration_s)
        self.rotation = np.asarray(rotation, dtype=float)
        self.pivot = np.asarray(pivot, dtype=float)

    def profile(self, t):
        """s, ds/dt, d2s/dt2 (s runs 0 -> 1)."""
        s, ds, dds = _min_jerk((np.asarray(t, dtype=float) - self.t_s) / self.duration_s)
        return s, ds / self.duration_s, dds / self.duration_s ** 2

    def turn(self, t):
        """The slip's rotation so far, exp(s(t) rotation)."""
        return Q.exp_rotation(self.profile(t)[0][..., None] * self.rotation)

    def point(self, t, position):
        """Position, velocity and acceleration (upper-arm coordinates) of a board point."""
        s, ds, dds = self.profile(t)
        lever0 = np.asarray(position, dtype=float) - self.pivot
        lever = Q.rotate(Q.exp_rotation(s[..., None] * self.rotation), lever0)
        # Before the slip the rotation is exactly the identity: p stays exactly p.
        moved = np.asarray(position, dtype=float) + (lever - lever0)
        r = np.broadcast_to(self.rotation, lever.shape)
        swing = np.cross(r, lever)
        return (moved, ds[..., None] * swing,
                dds[..., None] * swing + (ds * ds)[..., None] * np.cross(r, swing))


class Mounting:
    """A checked mounting (check_mounting): shoulder (3,), mount (4,), points (2, 3) for A
    and B, motion (shoulder_motion_m), slip (Slip or None)."""

    def __init__(self, shoulder, mount, points, motion, slip):
        self.shoulder, self.mount, self.points = shoulder, mount, points
        self.motion, self.slip = motion, slip

    @property
    def fixed_on_axis(self):
        """Both points on the humeral axis and staying there: eq 4's closed form holds."""
        return self.slip is None and not np.any(self.points[:, :2])

    @property
    def rotated(self):
        return self.slip is not None or not np.array_equal(self.mount, IDENTITY)

    @property
    def default(self):
        """Today's reference mounting: no `truth:` line, the historical code path."""
        return (self.fixed_on_axis and not self.rotated and not np.any(self.shoulder)
                and self.motion == 0.0)

    def mount_at(self, t):
        """The mount quaternion at each time t."""
        t = np.asarray(t, dtype=float)
        if self.slip is None:
            return np.broadcast_to(self.mount, t.shape + (4,))
        return Q.multiply(self.slip.turn(t), self.mount)

    def after_slip(self):
        """Mount and points once the slip is over (or as they are, without one)."""
        if self.slip is None:
            return self.mount, self.points
        end = self.slip.t_s + self.slip.duration_s
        return (self.mount_at(end), np.stack([self.slip.point(end, p)[0] for p in self.points]))


def _finite_vector(value, size, label):
    try:
        vector = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f'{label}: expected {size} numbers, got {value!r}') from None
    if vector.size != size:
        raise ValueError(f'{label}: expected {size} numbers, got {vector.size}')
    if not np.all(np.isfinite(vector)):
        raise ValueError(f'{label}: every value must be finite, got {_format(vector)}')
    return vector


def _finite_number(value, label):
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{label}: expected a number, got {value!r}') from None
    if not math.isfinite(number):
        raise ValueError(f'{label}: must be finite, got {number!r}')
    return number


def slip_rotation_vector(rotation, label='slip_rotation'):
    """Rotation vector (rad) of a slip given in degrees (x, y, z) or as a unit quaternion."""
    values = np.array(rotation, dtype=float).reshape(-1) if np.size(rotation) in (3, 4) \
        else None
    if values is None:
        raise ValueError(f'{label}: expected a rotation vector in degrees (3 numbers) or a '
                         f'unit quaternion (4 numbers), got {rotation!r}')
    values = _finite_vector(values, values.size, label)
    if values.size == 4:
        norm = float(np.linalg.norm(values))
        if abs(norm - 1.0) > MOUNT_NORM_TOLERANCE:
            raise ValueError(f'{label}: quaternion norm {norm:.9g} is not 1')
        vector = Q.log_rotation(values / norm)
    else:
        vector = np.deg2rad(values)
    angle = np.rad2deg(np.linalg.norm(vector))
    if angle > SLIP_LIMIT_DEG:
        raise ValueError(f'{label}: a {angle:.6g} deg slip is beyond {SLIP_LIMIT_DEG:g} deg')
    return vector


def check_mounting(duration_s, upper_arm=UPPER_ARM_M, accel_a=None, accel_b=None,
                   shoulder=(0.0, 0.0, 0.0), mount=IDENTITY, accel_a_pos=None,
                   accel_b_pos=None, shoulder_motion_m=0.0, slip_time=None,
                   slip_rotation=None, slip_duration=SLIP_DURATION_S, slip_pivot=None,
                   names=None):
    """The mounting simulate() uses, or ValueError naming the parameter that no patient has.

    names maps parameter names to the labels the messages use (the command line passes its
    option names). Refused: non-finite values; a shoulder farther than SHOULDER_LIMIT_M from
    the robot's origin; a mount quaternion whose norm is off 1 by more than 1e-6; a point
    above the shoulder centre, farther from it than the upper arm or more than
    OFF_AXIS_LIMIT_M off the humeral axis; both accel_a and accel_a_pos (or _b); a shoulder
    motion outside 0-SHOULDER_MOTION_LIMIT_M; a slip time without a slip rotation or the
    reverse, a slip outside the session or beyond SLIP_LIMIT_DEG.
    """
    names = names or {}

    def label(name):
        return names.get(name, name)

    points = []
    for point, distance, position in (('a', accel_a, accel_a_pos), ('b', accel_b, accel_b_pos)):
        if position is None:
            d = {'a': ACCEL_A_M, 'b': ACCEL_B_M}[point] if distance is None else distance
            points.append(np.array([0.0, 0.0, -_finite_number(d, label(f'accel_{point}'))]))
            continue
        if distance is not None:
            raise ValueError(f'{label(f"accel_{point}")} and {label(f"accel_{point}_pos")} '
                             'both give point ' + point.upper() + '; give one')
        p = _finite_vector(position, 3, label(f'accel_{point}_pos'))
        reach = float(np.linalg.norm(p))
        if p[2] >= 0.0:
            raise ValueError(f'{label(f"accel_{point}_pos")}: z = {p[2]:g} m is not below the '
                             'shoulder centre (the upper arm runs along -z)')
        if reach > upper_arm:
            raise ValueError(f'{label(f"accel_{point}_pos")}: {reach:.6g} m from the shoulder '
                             f'centre, farther than the upper arm ({upper_arm:g} m)')
        off_axis = float(np.hypot(p[0], p[1]))
        if off_axis > OFF_AXIS_LIMIT_M:
            raise ValueError(f'{label(f"accel_{point}_pos")}: {off_axis:.6g} m off the humeral '
                             f'axis, more than {OFF_AXIS_LIMIT_M:g} m')
        points.append(p)
    points = np.stack(points)

    shoulder = _finite_vector(shoulder, 3, label('shoulder'))
    distance = float(np.linalg.norm(shoulder))
    if distance > SHOULDER_LIMIT_M:
        raise ValueError(f'{label("shoulder")}: {distance:.6g} m from the robot\'s origin, more '
                         f'than {SHOULDER_LIMIT_M:g} m')
    mount = _finite_vector(mount, 4, label('mount'))
    norm = float(np.linalg.norm(mount))
    if abs(norm - 1.0) > MOUNT_NORM_TOLERANCE:
        raise ValueError(f'{label("mount")}: norm {norm:.9g} is not 1 (a unit quaternion, '
                         'scalar first)')
    if not np.array_equal(mount, IDENTITY):
        mount = mount / norm
    motion = _finite_number(shoulder_motion_m, label('shoulder_motion_m'))
    if not 0.0 <= motion <= SHOULDER_MOTION_LIMIT_M:
        raise ValueError(f'{label("shoulder_motion_m")}: {motion:g} m is outside 0-'
                         f'{SHOULDER_MOTION_LIMIT_M:g} m')

    slip = None
    if (slip_time is None) != (slip_rotation is None):
        raise ValueError(f'{label("slip_time")} and {label("slip_rotation")} go together')
    if slip_time is not None:
        start = _finite_number(slip_time, label('slip_time'))
        length = _finite_number(slip_duration, label('slip_duration'))
        if length <= 0.0:
            raise ValueError(f'{label("slip_duration")}: must be > 0 s, got {length:g}')
        if start < 0.0 or start + length > duration_s:
            raise ValueError(f'{label("slip_time")}: the slip over {start:g}-{start + length:g} s '
                             f'does not lie inside the {duration_s:g} s session')
        rotation = slip_rotation_vector(slip_rotation, label('slip_rotation'))
        pivot = (np.array([0.0, 0.0, 0.5 * (points[0, 2] + points[1, 2])]) if slip_pivot is None
                 else _finite_vector(slip_pivot, 3, label('slip_pivot')))
        slip = Slip(start, length, rotation, pivot)
    return Mounting(shoulder, mount, points, motion, slip)


def patient(seed):
    """Keyword arguments of simulate() for a randomly drawn, realistic patient and mounting.

    Upper arm 0.22-0.38 m, forearm 0.20-0.33 m; the shoulder centre uniform in a 10 cm ball
    around the robot's origin; the board turned on the arm by up to 15 deg about a uniformly
    random axis; points A and B 2-6 cm off the humeral axis (each its own distance, the arm
    tapers; one common side, the board's), B 0.12 m farther down than A, A at least 5 cm
    below the shoulder centre and B at least 2 cm above the elbow.
    """
    rng = np.random.default_rng(seed)
    upper_arm = rng.uniform(0.22, 0.38)
    forearm = rng.uniform(0.20, 0.33)
    direction = rng.normal(size=3)
    shoulder = 0.10 * rng.uniform() ** (1.0 / 3.0) * direction / np.linalg.norm(direction)
    axis = rng.normal(size=3)
    turn = np.deg2rad(rng.uniform(0.0, 15.0)) * axis / np.linalg.norm(axis)
    mount = Q.exp_rotation(turn)
    d_a = rng.uniform(0.05, upper_arm - 0.14)
    side = rng.uniform(0.0, 2.0 * np.pi)
    radial = rng.uniform(0.02, 0.06, 2)
    positions = [(r * np.cos(side), r * np.sin(side), -d) for r, d in zip(radial,
                                                                          (d_a, d_a + 0.12))]
    return {'upper_arm': float(upper_arm), 'forearm': float(forearm),
            'shoulder': tuple(float(v) for v in shoulder),
            'mount': tuple(float(v) for v in mount),
            'accel_a_pos': tuple(float(v) for v in positions[0]),
            'accel_b_pos': tuple(float(v) for v in positions[1])}


def _vector_field(fields, name, size):
    if fields is None or name not in fields:
        return None
    values = np.array([float(v) for v in fields[name].split(',')])
    if values.size != size:
        raise ValueError(f'truth comment {name}: expected {size} numbers, got {fields[name]!r}')
    return values


def truth_parameters(comments):
    """The true patient and mounting of a simulated session, from its comment lines.

    Returns None for a file without the simulator's `geometry:` line, else a dict with the
    calibration file's keys upper_arm_m, forearm_m, shoulder_m (3), mount (4), accel_a_m (3),
    accel_b_m (3), gyro_bias_radps (3, None if not recorded) and handle_offset (4),
    shoulder_motion_m, rest_start_s, and slip: None or a dict t_s, duration_s, rotation_deg
    (3), pivot_m (3), mount_after (4), accel_a_m_after, accel_b_m_after (3 each). Sessions
    written before these parameters existed (no `truth:` line) read as the reference
    mounting: shoulder at the origin, identity mount, points on the axis.
    """
    geometry = session.comment_fields(comments, 'geometry')
    if geometry is None:
        return None
    truth = session.comment_fields(comments, 'truth')
    gyro = session.comment_fields(comments, 'gyro')
    slip = session.comment_fields(comments, 'slip')
    rest = session.comment_fields(comments, 'trajectory')

    def pick(name, size, fallback):
        value = _vector_field(truth, name, size)
        return np.array(fallback, dtype=float) if value is None else value

    lengths = truth if truth is not None and 'upper_arm' in truth else geometry
    result = {
        'upper_arm_m': float(lengths['upper_arm']),
        'forearm_m': float(lengths['forearm']),
        'shoulder_m': pick('shoulder', 3, [0.0, 0.0, 0.0]),
        'mount': pick('mount', 4, IDENTITY),
        'accel_a_m': pick('accel_a_pos', 3, [0.0, 0.0, -float(geometry['accel_a'])]),
        'accel_b_m': pick('accel_b_pos', 3, [0.0, 0.0, -float(geometry['accel_b'])]),
        'gyro_bias_radps': _vector_field(gyro, 'bias_rad_s', 3),
        'handle_offset': _vector_field(geometry, 'handle_offset', 4),
        'shoulder_motion_m': float(truth.get('shoulder_motion_m', 0.0)) if truth else 0.0,
        'rest_start_s': float(rest['rest_start_s']) if rest else 0.0,
        'slip': None,
    }
    if slip is not None:
        result['slip'] = {
            't_s': float(slip['t_s']), 'duration_s': float(slip['duration_s']),
            'rotation_deg': _vector_field(slip, 'rotation_deg', 3),
            'pivot_m': _vector_field(slip, 'pivot', 3),
            'mount_after': _vector_field(slip, 'mount_after', 4),
            'accel_a_m_after': _vector_field(slip, 'accel_a_pos_after', 3),
            'accel_b_m_after': _vector_field(slip, 'accel_b_pos_after', 3),
        }
    return result


def simulate(scenario, duration_s, seed, upper_arm=UPPER_ARM_M, forearm=FOREARM_M,
             accel_a=None, accel_b=None, handle_offset=(1.0, 0.0, 0.0, 0.0),
             oversample=4, ideal=False, noise=None, bias=None, saturation=None, filters=None,
             quantise=None, shoulder=(0.0, 0.0, 0.0), mount=IDENTITY, accel_a_pos=None,
             accel_b_pos=None, slip_time=None, slip_rotation=None,
             slip_duration=SLIP_DURATION_S, slip_pivot=None, shoulder_motion_m=0.0,
             rest_start_s=0.0, rest_elevation_deg=REST_ELEVATION_DEG):
    """Simulate one session; returns a session.Session (columns dict + `comments`).

    Patient and mounting (module docstring; check_mounting refuses what no patient has):
    accel_a / accel_b (m down the humeral axis, default 0.10 / 0.22) or accel_a_pos /
    accel_b_pos (upper-arm coordinates), shoulder (robot frame), mount (board -> upper arm),
    shoulder_motion_m, and a slip: slip_time (s), slip_rotation (degrees x, y, z in upper-arm
    axes, or a unit quaternion), slip_duration, slip_pivot (default: on the humeral axis
    half-way between A and B). rest_start_s: the arm hangs (theta2 = rest_elevation_deg) for
    that long first (build_trajectory). patient(seed) draws a whole patient.

    ideal=True switches off every imperfection; noise, bias (rate bias and REF offsets),
    saturation (sensor ranges), filters (analog output filters) and quantise (ADC) can also be
    set one by one (None: follow `ideal`). Without quantisation there are no adc_* columns and
    the SI columns equal the (filtered, clipped, noisy as requested) sensor signals exactly.
    The trajectory depends only on scenario, duration and seed, never on these switches.

    noise=False also removes the ADC's own conversion noise, so quantisation is undithered:
    a constant input keeps a fixed error of up to +-1/2 LSB. For the gyros the constant REF pin
    (which every rate is decoded against) then adds a fixed rate offset of up to +-8.5e-4 rad/s
    per axis, on top of true_bias and in motion as at rest; the rate channel's own error partly
    cancels it at rest only. With noise on, the 0.5 LSB conversion noise dithers it away
    (< 1e-5 rad/s in the mean). For noise-free data whose mean gyro error is the bias alone,
    use quantise=False too.
    """
    def switch(value):
        return (not ideal) if value is None else bool(value)

    noise, bias, saturation = switch(noise), switch(bias), switch(saturation)
    filters, quantise = switch(filters), switch(quantise)
    if oversample < 1:
        raise ValueError('oversample must be at least 1')
    rows = int(round(duration_s * OUTPUT_RATE_HZ)) + 1
    if rows < 2:
        raise ValueError('duration must be at least one output period')
    mounting = check_mounting(duration_s, upper_arm, accel_a, accel_b, shoulder, mount,
                              accel_a_pos, accel_b_pos, shoulder_motion_m, slip_time,
                              slip_rotation, slip_duration, slip_pivot)
    streams = _streams(seed)
    trajectory = build_trajectory(scenario, duration_s, streams[0], rest_start_s,
                                  rest_elevation_deg)
    parameter_rng, sensor_rng, adc_rng, robot_rng = (np.random.default_rng(s)
                                                     for s in streams[1:])
    # Drawn whether used or not, so that switching bias off leaves every other draw alone.
    true_bias = parameter_rng.uniform(-GYRO_BIAS_RAD_S, GYRO_BIAS_RAD_S, 3)
    ref_v = GYRO_REF_V + parameter_rng.uniform(-GYRO_REF_OFFSET_V, GYRO_REF_OFFSET_V, 3)
    if not bias:
        true_bias, ref_v = np.zeros(3), np.full(3, GYRO_REF_V)

    pre = int(round(PRE_ROLL_S * INTERNAL_RATE_HZ))
    steps = np.arange(-pre, (rows - 1) * SUBSTEPS + 1)
    t_fine = steps / INTERNAL_RATE_HZ
    theta, rate, acceleration = trajectory.evaluate(t_fine)
    qs = kinematics.zxz_to_quat(theta[:, :3])
    omega = body_rate(theta, rate)
    shoulder_position = shoulder_acceleration = None
    if mounting.motion > 0.0:
        lift, _, shoulder_acceleration = shoulder_motion(theta, rate, acceleration,
                                                         mounting.motion)
        shoulder_position = mounting.shoulder + lift
    elif np.any(mounting.shoulder):
        shoulder_position = np.broadcast_to(mounting.shoulder, omega.shape)
    if mounting.fixed_on_axis:
        # The closed form along the axis: the reference board's readings stay bit for bit.
        axis_acceleration = humeral_axis_acceleration(theta, rate, acceleration)
        forces = [specific_force(qs, axis_acceleration, -p[2], shoulder_acceleration)
                  for p in mounting.points]
    else:
        alpha = body_rate_derivative(theta, rate, acceleration)
        forces = []
        for p in mounting.points:
            if mounting.slip is None:
                motion = (p, None, None)
            else:
                motion = mounting.slip.point(t_fine, p)
            forces.append(point_specific_force(qs, omega, alpha, *motion,
                                               shoulder_acceleration=shoulder_acceleration))
    mount_fine = None
    if mounting.rotated:
        # The readings are the board's: v_board = R(mount)^T v_arm; while the board slips its
        # own turning rate adds to the arm's.
        mount_fine = mounting.mount_at(t_fine)
        arm_rate = omega
        if mounting.slip is not None:
            arm_rate = omega + (mounting.slip.profile(t_fine)[1][:, None]
                                * mounting.slip.rotation)
        omega = Q.rotate_inverse(mount_fine, arm_rate)
        forces = [Q.rotate_inverse(mount_fine, f) for f in forces]

    # Accelerometers: clip the true force, add the sensor's noise, then the output filter.
    accel_in = np.stack([forces[p][:, axis] for p, axis in ACCEL_SOURCE], axis=-1)
    if saturation:
        limit = ACCEL_RANGE_G * GRAVITY
        accel_in = np.clip(accel_in, -limit, limit)
    gyro_in = omega + true_bias
    if saturation:
        limit = np.deg2rad(GYRO_RANGE_DPS)
        gyro_in = np.clip(gyro_in, -limit, limit)
    # White noise of density n sampled at fs has rms n * sqrt(fs / 2).
    bandwidth_root = np.sqrt(INTERNAL_RATE_HZ / 2.0)
    accel_noise = sensor_rng.normal(0.0, ACCEL_NOISE_G_RTHZ * GRAVITY * bandwidth_root,
                                    accel_in.shape)
    gyro_noise = sensor_rng.normal(0.0, np.deg2rad(GYRO_NOISE_DPS_RTHZ) * bandwidth_root,
                                   gyro_in.shape)
    ref_noise = sensor_rng.normal(0.0, GYRO_REF_NOISE_V_RTHZ * bandwidth_root, gyro_in.shape)
    noise_gain = 1.0 if noise else 0.0
    accel_noise, gyro_noise, ref_noise = (noise_gain * n for n in (accel_noise, gyro_noise,
                                                                   ref_noise))
    accel_v = accel_volts(accel_in + accel_noise)
    gyro_v = np.concatenate([gyro_volts(gyro_in + gyro_noise, ref_v),
                             ref_v + ref_noise], axis=-1)
    if filters:
        accel_rest = accel_volts(accel_in[0])
        gyro_rest = np.concatenate([gyro_volts(gyro_in[0], ref_v), ref_v])
        accel_v = first_order_lowpass(accel_v, ACCEL_FILTER_HZ, INTERNAL_RATE_HZ, accel_rest)
        gyro_v = first_order_lowpass(gyro_v, GYRO_FILTER_HZ, INTERNAL_RATE_HZ, gyro_rest)

    sample = pre + np.arange(rows) * SUBSTEPS
    analog = np.concatenate([accel_v[sample], gyro_v[sample]], axis=-1)
    counts = adc_convert(analog, oversample, adc_rng if noise else None,
                         ADC_NOISE_LSB if noise else 0.0, quantise)
    adc = {name: counts[:, i] for i, name in enumerate(ADC_COLUMNS)}
    measured = decode(adc, oversample)

    # Robot: exact kinematics at the sample instants, plus its own small noise.
    theta_out = theta[sample]
    qs_true, _, _, qh_true, _, wrist_true = kinematics.forward(theta_out, upper_arm, forearm)
    if shoulder_position is not None:
        wrist_true = wrist_true + shoulder_position[sample]   # the robot's frame
    wrist_noise = noise_gain * robot_rng.normal(0.0, WRIST_NOISE_M, wrist_true.shape)
    hand_noise = noise_gain * robot_rng.normal(0.0, HAND_NOISE_RAD, wrist_true.shape)
    wrist = wrist_true + wrist_noise
    hand_h = Q.normalise(Q.multiply(qh_true, Q.exp_rotation(hand_noise)))
    offset = Q.normalise(np.asarray(handle_offset, dtype=float))
    hand_r = Q.normalise(Q.multiply(hand_h, Q.conjugate(offset)))   # Q_H = Q_R * offset

    t = np.arange(rows) / OUTPUT_RATE_HZ
    columns = {'t': t}
    columns.update({f'gyro_{a}': measured[f'gyro_{a}'] for a in XYZ})
    for point in ('a', 'b'):
        columns.update({f'acc_{point}_{a}': measured[f'acc_{point}_{a}'] for a in XYZ})
    columns.update({f'wrist_{a}': wrist[:, i] for i, a in enumerate(XYZ)})
    columns.update({f'hand_q{i}': hand_r[:, i] for i in range(4)})
    if quantise:
        columns.update(adc)
    columns.update({f'true_theta{i + 1}': theta_out[:, i] for i in range(7)})
    columns.update({f'true_qs{i}': qs_true[:, i] for i in range(4)})
    columns.update({f'true_bias_{a}': np.full(rows, true_bias[i]) for i, a in enumerate(XYZ)})
    columns.update({f'true_gyro_{a}': omega[sample, i] for i, a in enumerate(XYZ)})
    for point, force in zip(('a', 'b'), forces):
        columns.update({f'true_acc_{point}_{a}': force[sample, i] for i, a in enumerate(XYZ)})
    columns.update({f'true_wrist_{a}': wrist_true[:, i] for i, a in enumerate(XYZ)})
    columns.update({f'true_hand_q{i}': qh_true[:, i] for i in range(4)})
    if mounting.motion > 0.0:
        columns.update({f'true_shoulder_{a}': shoulder_position[sample, i]
                        for i, a in enumerate(XYZ)})
    if mounting.slip is not None:
        columns.update({f'true_mount_q{i}': mount_fine[sample, i] for i in range(4)})

    switches = ' '.join(f'{name}={int(value)}' for name, value in
                        [('noise', noise), ('bias', bias), ('saturation', saturation),
                         ('filters', filters), ('quantise', quantise)])
    comments = [
        f'armpose.simulate: scenario={scenario} seed={seed} duration={duration_s:g} '
        f'rate_hz={OUTPUT_RATE_HZ} rows={rows} internal_rate_hz={INTERNAL_RATE_HZ}',
        f'switches: {switches}',
        f'geometry: upper_arm={upper_arm:g} forearm={forearm:g} '
        f'accel_a={-mounting.points[0, 2]:g} accel_b={-mounting.points[1, 2]:g} '
        f'handle_offset={_format(offset)}',
        f'accel: model=ADXL203 range_g={ACCEL_RANGE_G:g} noise_ug_rthz={ACCEL_NOISE_G_RTHZ * 1e6:g} '
        f'filter_hz={ACCEL_FILTER_HZ:g} zero_g_v=supply/2 v_per_g=supply/5 gravity={GRAVITY:g}',
        f'gyro: model=ADXRS150 range_dps={GYRO_RANGE_DPS:g} noise_dps_rthz={GYRO_NOISE_DPS_RTHZ:g} '
        f'filter_hz={GYRO_FILTER_HZ:g} sensitivity_mv_dps={GYRO_SENSITIVITY_V_PER_DPS * 1e3:g} '
        f'ref_v={_format(ref_v)} ref_noise_uv_rthz={GYRO_REF_NOISE_V_RTHZ * 1e6:g} '
        f'bias_rad_s={_format(true_bias)}',
        f'adc: bits={ADC_BITS} vref={ADC_VREF_V:g} divider={ADC_DIVIDER:.6f} '
        f'oversample={oversample} supply={SUPPLY_V:.1f}',
        f'adc_model: noise_lsb={ADC_NOISE_LSB if noise else 0:g} '
        'conversions=burst_at_sample_instant columns=sum_of_codes',
        f'robot: wrist_noise_m={WRIST_NOISE_M if noise else 0:g} '
        f'hand_noise_deg={np.rad2deg(HAND_NOISE_RAD) if noise else 0:g} hand_q=Q_H*conj(offset)',
        'impacts: t_s=' + (_format([r.t_hit for r in trajectory.impacts]) or 'none')
        + ' frequency_hz=' + (_format([r.frequency for r in trajectory.impacts]) or 'none'),
    ]
    comments += _truth_comments(mounting, trajectory, upper_arm, forearm, rest_start_s,
                                rest_elevation_deg)
    return session.Session(columns, comments)


def _truth_comments(mounting, trajectory, upper_arm, forearm, rest_start_s,
                    rest_elevation_deg):
    """The comment lines of non-default patients: none for the reference mounting."""
    lines = []
    if not mounting.default:
        # The lengths again, exactly: the geometry line's %g keeps six digits.
        line = (f'truth: upper_arm={_exact([upper_arm])} forearm={_exact([forearm])} '
                f'shoulder={_exact(mounting.shoulder)} mount={_exact(mounting.mount)} '
                f'accel_a_pos={_exact(mounting.points[0])} '
                f'accel_b_pos={_exact(mounting.points[1])}')
        if mounting.motion > 0.0:
            line += (f' shoulder_motion_m={_exact([mounting.motion])} '
                     f'shoulder_motion_dir={_exact(SHOULDER_MOTION_DIRECTION)} '
                     'shoulder_motion_model=1-cos(elevation)')
        lines.append(line)
    if mounting.slip is not None:
        slip = mounting.slip
        mount_after, points_after = mounting.after_slip()
        lines.append(f'slip: t_s={_exact([slip.t_s])} duration_s={_exact([slip.duration_s])} '
                     f'rotation_deg={_exact(np.rad2deg(slip.rotation))} '
                     f'pivot={_exact(slip.pivot)} mount_after={_exact(mount_after)} '
                     f'accel_a_pos_after={_exact(points_after[0])} '
                     f'accel_b_pos_after={_exact(points_after[1])} profile=minimum_jerk')
    if rest_start_s > 0.0:
        rise = trajectory.segments[0]
        lines.append(f'trajectory: rest_start_s={_exact([rest_start_s])} '
                     f'rest_theta2_deg={_exact([rest_elevation_deg])} '
                     f'rise_end_s={_exact([rise.t_end])}')
    return lines


def _parse_quaternion(text):
    values = [float(v) for v in text.split(',')]
    if len(values) != 4 or np.linalg.norm(values) == 0:
        raise argparse.ArgumentTypeError('expected q0,q1,q2,q3 with a non-zero norm')
    return values


def _numbers(size, what):
    """argparse type: `size` comma-separated numbers (their plausibility is check_mounting's)."""
    def parse(text):
        try:
            values = [float(v) for v in text.split(',')]
        except ValueError:
            raise argparse.ArgumentTypeError(f'expected {what}, got {text!r}') from None
        if len(values) != size:
            raise argparse.ArgumentTypeError(f'expected {what} ({size} numbers), got {text!r}')
        return values
    return parse


# Options whose value is a comma-separated vector: argparse would read a value starting
# with '-' (a negative first component) as another option.
VECTOR_OPTIONS = ('--handle-offset', '--shoulder', '--mount', '--accel-a-pos', '--accel-b-pos',
                  '--slip-deg')

OPTION_NAMES = {'accel_a': '--accel-a', 'accel_b': '--accel-b', 'shoulder': '--shoulder',
                'mount': '--mount', 'accel_a_pos': '--accel-a-pos',
                'accel_b_pos': '--accel-b-pos', 'shoulder_motion_m': '--shoulder-motion',
                'slip_time': '--slip-time', 'slip_rotation': '--slip-deg',
                'slip_duration': '--slip-duration'}


def _attach_vector_values(argv):
    argv = list(argv)
    joined = []
    index = 0
    while index < len(argv):
        if argv[index] in VECTOR_OPTIONS and index + 1 < len(argv) \
                and not argv[index + 1].startswith('--'):
            joined.append(f'{argv[index]}={argv[index + 1]}')
            index += 2
        else:
            joined.append(argv[index])
            index += 1
    return joined


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m armpose.simulate', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--scenario', choices=SCENARIOS, required=True)
    parser.add_argument('--duration', type=float, default=20.0, help='seconds (default 20)')
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--output', required=True, help='session CSV to write')
    parser.add_argument('--upper-arm', type=float, default=UPPER_ARM_M)
    parser.add_argument('--forearm', type=float, default=FOREARM_M)
    point_a = parser.add_mutually_exclusive_group()
    point_a.add_argument('--accel-a', type=float, default=None,
                         help=f'point A, m down the humeral axis (default {ACCEL_A_M:g})')
    point_a.add_argument('--accel-a-pos', type=_numbers(3, 'X,Y,Z'), default=None,
                         metavar='X,Y,Z', help='point A in upper-arm coordinates (m)')
    point_b = parser.add_mutually_exclusive_group()
    point_b.add_argument('--accel-b', type=float, default=None,
                         help=f'point B, m down the humeral axis (default {ACCEL_B_M:g})')
    point_b.add_argument('--accel-b-pos', type=_numbers(3, 'X,Y,Z'), default=None,
                         metavar='X,Y,Z', help='point B in upper-arm coordinates (m)')
    parser.add_argument('--shoulder', type=_numbers(3, 'X,Y,Z'), default=[0.0, 0.0, 0.0],
                        metavar='X,Y,Z',
                        help='shoulder centre in the robot base frame, m (default 0,0,0)')
    parser.add_argument('--mount', type=_numbers(4, 'Q0,Q1,Q2,Q3'), default=list(IDENTITY),
                        metavar='Q0,Q1,Q2,Q3',
                        help='unit quaternion board -> upper arm, v_arm = R(mount) v_board '
                        '(default identity)')
    parser.add_argument('--shoulder-motion', type=float, default=0.0, metavar='M',
                        help='clavicle lift of the shoulder centre with the arm horizontal, m '
                        f'(0-{SHOULDER_MOTION_LIMIT_M:g}, default 0)')
    parser.add_argument('--slip-time', type=float, default=None, metavar='S',
                        help='the board slips on the arm from this time (s)')
    parser.add_argument('--slip-deg', type=_numbers(3, 'X,Y,Z'), default=None, metavar='X,Y,Z',
                        help='the slip: rotation vector in degrees, upper-arm axes')
    parser.add_argument('--slip-duration', type=float, default=SLIP_DURATION_S, metavar='S',
                        help=f'seconds the slip takes (default {SLIP_DURATION_S:g})')
    parser.add_argument('--rest-start', type=float, default=0.0, metavar='S',
                        help='the arm hangs at rest for this long before the scenario '
                        '(default 0)')
    parser.add_argument('--handle-offset', type=_parse_quaternion, default=[1.0, 0.0, 0.0, 0.0],
                        help='q0,q1,q2,q3 with Q_H = Q_R * offset (default identity)')
    parser.add_argument('--oversample', type=int, default=4)
    parser.add_argument('--ideal', action='store_true',
                        help='no noise, bias, saturation, filters or quantisation')
    args = parser.parse_args(_attach_vector_values(sys.argv[1:] if argv is None else argv))
    geometry = dict(accel_a=args.accel_a, accel_b=args.accel_b, shoulder=args.shoulder,
                    mount=args.mount, accel_a_pos=args.accel_a_pos,
                    accel_b_pos=args.accel_b_pos, shoulder_motion_m=args.shoulder_motion,
                    slip_time=args.slip_time, slip_rotation=args.slip_deg,
                    slip_duration=args.slip_duration)
    try:
        check_mounting(args.duration, args.upper_arm, names=OPTION_NAMES, **geometry)
    except ValueError as error:
        parser.error(str(error))
    if not (math.isfinite(args.rest_start) and args.rest_start >= 0.0):
        parser.error(f'--rest-start: must be a finite number of seconds >= 0, '
                     f'got {args.rest_start!r}')
    started = time.perf_counter()
    columns = simulate(args.scenario, args.duration, args.seed, upper_arm=args.upper_arm,
                       forearm=args.forearm, handle_offset=args.handle_offset,
                       oversample=args.oversample, ideal=args.ideal,
                       rest_start_s=args.rest_start, **geometry)
    session.write_session(args.output, columns, columns.comments)
    print(f'{args.output}: {len(columns["t"])} rows, {len(columns)} columns, '
          f'{time.perf_counter() - started:.2f} s', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
