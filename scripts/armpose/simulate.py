"""Seeded simulator of an armpose session (DESIGN.md sections 4 and 5).

The arm follows analytic joint-space trajectories, so every quantity is exact at any instant:
Q_s = T(theta1..3); the body rate is the analytic zxz rate; points A and B at distances d down
the humeral axis have the analytic second derivative of R(Q_s)[0,0,-d]. The analog front end
(clipping, noise, first-order output filters) runs at INTERNAL_RATE_HZ and is sampled at
OUTPUT_RATE_HZ; the ADC converts a burst of `oversample` conversions at each sample instant and
writes their sum. The SI columns are `decode()` of those sums, so a session is one consistent
measurement. Rows: t = k / 1000 for k = 0 .. duration * 1000, i.e. duration * 1000 + 1 rows.

    python -m armpose.simulate --scenario wall --duration 20 --seed 1 --output wall.csv
"""
import argparse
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

# Reference board (DESIGN.md section 4).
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


def specific_force(qs, axis_acceleration, distance):
    """f = R(Q_s)^T (a - g_vec) at `distance` down the humeral axis, g_vec = [0, 0, -g]."""
    base = distance * axis_acceleration
    base[..., 2] += GRAVITY
    return Q.rotate_inverse(qs, base)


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


def build_trajectory(scenario, duration_s, seed):
    """Trajectory of a scenario; `seed` is an int or a numpy SeedSequence.

    All start with a 0.5 s hold at a random posture, then reach between random targets:
    slow: 1.5-2.5 s reaches, peak body rate 0.6-1.0 rad/s, 0.2-0.6 s pauses;
    fast: 0.4-0.7 s reaches, peak 1.6-2.2 rad/s, 0.1-0.3 s pauses;
    wall: alternately a wall hit (0.3-0.5 s approach, 1.0-1.6 rad/s at the wall, 10-20 ms stop,
    ringing 0.5-1.5 deg, 10-16 Hz, decay 0.1-0.2 s, 4.5-7.5 g at B) and a 0.4-0.7 s return;
    static: the arm never moves.
    """
    if scenario not in SCENARIOS:
        raise ValueError(f'unknown scenario {scenario!r}; choose from {", ".join(SCENARIOS)}')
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


def session_trajectory(scenario, duration_s, seed):
    """The trajectory that simulate(scenario, duration_s, seed, ...) follows."""
    return build_trajectory(scenario, duration_s, _streams(seed)[0])


def _format(values):
    return ','.join(f'{v:.9g}' for v in np.ravel(values))


def simulate(scenario, duration_s, seed, upper_arm=UPPER_ARM_M, forearm=FOREARM_M,
             accel_a=ACCEL_A_M, accel_b=ACCEL_B_M, handle_offset=(1.0, 0.0, 0.0, 0.0),
             oversample=4, ideal=False, noise=None, bias=None, saturation=None, filters=None,
             quantise=None):
    """Simulate one session; returns a session.Session (columns dict + `comments`).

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
    streams = _streams(seed)
    trajectory = build_trajectory(scenario, duration_s, streams[0])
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
    axis_acceleration = humeral_axis_acceleration(theta, rate, acceleration)
    forces = [specific_force(qs, axis_acceleration, accel_a),
              specific_force(qs, axis_acceleration, accel_b)]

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

    switches = ' '.join(f'{name}={int(value)}' for name, value in
                        [('noise', noise), ('bias', bias), ('saturation', saturation),
                         ('filters', filters), ('quantise', quantise)])
    comments = [
        f'armpose.simulate: scenario={scenario} seed={seed} duration={duration_s:g} '
        f'rate_hz={OUTPUT_RATE_HZ} rows={rows} internal_rate_hz={INTERNAL_RATE_HZ}',
        f'switches: {switches}',
        f'geometry: upper_arm={upper_arm:g} forearm={forearm:g} accel_a={accel_a:g} '
        f'accel_b={accel_b:g} handle_offset={_format(offset)}',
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
    return session.Session(columns, comments)


def _parse_quaternion(text):
    values = [float(v) for v in text.split(',')]
    if len(values) != 4 or np.linalg.norm(values) == 0:
        raise argparse.ArgumentTypeError('expected q0,q1,q2,q3 with a non-zero norm')
    return values


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m armpose.simulate', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--scenario', choices=SCENARIOS, required=True)
    parser.add_argument('--duration', type=float, default=20.0, help='seconds (default 20)')
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--output', required=True, help='session CSV to write')
    parser.add_argument('--upper-arm', type=float, default=UPPER_ARM_M)
    parser.add_argument('--forearm', type=float, default=FOREARM_M)
    parser.add_argument('--accel-a', type=float, default=ACCEL_A_M)
    parser.add_argument('--accel-b', type=float, default=ACCEL_B_M)
    parser.add_argument('--handle-offset', type=_parse_quaternion, default=[1.0, 0.0, 0.0, 0.0],
                        help='q0,q1,q2,q3 with Q_H = Q_R * offset (default identity)')
    parser.add_argument('--oversample', type=int, default=4)
    parser.add_argument('--ideal', action='store_true',
                        help='no noise, bias, saturation, filters or quantisation')
    args = parser.parse_args(argv)
    started = time.perf_counter()
    columns = simulate(args.scenario, args.duration, args.seed, upper_arm=args.upper_arm,
                       forearm=args.forearm, accel_a=args.accel_a, accel_b=args.accel_b,
                       handle_offset=args.handle_offset, oversample=args.oversample,
                       ideal=args.ideal)
    session.write_session(args.output, columns, columns.comments)
    print(f'{args.output}: {len(columns["t"])} rows, {len(columns)} columns, '
          f'{time.perf_counter() - started:.2f} s', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
