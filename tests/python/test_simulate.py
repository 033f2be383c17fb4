"""Simulator: reproducibility, physical truth, sensor and ADC models, scenario properties."""
import os
import subprocess
import sys

import numpy as np
import pytest

from armpose import kinematics
from armpose import quat as Q
from armpose import session
from armpose import simulate as S

SCRIPTS = os.path.join(os.path.dirname(__file__), '..', '..', 'scripts')
G = S.GRAVITY
ACCEL_LSB = S.ADC_VREF_V / S.ADC_FULL_SCALE / S.ADC_DIVIDER / (S.SUPPLY_V / 5.0) * G
VOLT_LSB = S.ADC_VREF_V / S.ADC_FULL_SCALE / S.ADC_DIVIDER


def vectors(columns, prefix, names='xyz'):
    return np.stack([columns[prefix + n] for n in names], axis=-1)


@pytest.fixture(scope='module')
def ideal_wall():
    return S.simulate('wall', 3.0, 11, ideal=True)


@pytest.fixture(scope='module')
def wall():
    return S.simulate('wall', 6.0, 4)


@pytest.fixture(scope='module')
def static():
    return S.simulate('static', 20.0, 3)


# --- reproducibility and layout -------------------------------------------------------------

def test_same_seed_same_file_other_seed_differs(tmp_path):
    paths = []
    for name, seed in [('a', 7), ('b', 7), ('c', 8)]:
        path = tmp_path / f'{name}.csv'
        columns = S.simulate('fast', 1.0, seed)
        session.write_session(path, columns, columns.comments)
        paths.append(path.read_bytes())
    assert paths[0] == paths[1]
    assert paths[0] != paths[2]


def test_switches_leave_the_trajectory_alone():
    noisy = S.simulate('slow', 1.0, 5)
    ideal = S.simulate('slow', 1.0, 5, ideal=True)
    for i in range(1, 8):
        np.testing.assert_array_equal(noisy[f'true_theta{i}'], ideal[f'true_theta{i}'])


def test_rows_time_and_columns():
    columns = S.simulate('slow', 1.5, 2)
    assert len(columns['t']) == 1501            # t = 0 .. duration inclusive, at 1 kHz
    np.testing.assert_array_equal(columns['t'], np.arange(1501) / 1000.0)
    for name in session.SESSION_COLUMNS + session.TRUTH_COLUMNS + S.ADC_COLUMNS:
        assert name in columns, name
    for name in S.ADC_COLUMNS:
        counts = columns[name]
        assert counts.dtype == np.int64
        assert counts.min() >= 0 and counts.max() <= 4 * 4095
    assert 'adc: bits=12 vref=3.3 divider=0.666667 oversample=4 supply=5.0' in columns.comments


def test_si_columns_are_the_decode_of_the_written_counts(tmp_path):
    path = tmp_path / 's.csv'
    columns = S.simulate('wall', 1.0, 3, oversample=3)
    session.write_session(path, columns, columns.comments)
    read = session.read_session(path)
    oversample = int(session.comment_fields(read.comments, 'adc')['oversample'])
    assert oversample == 3
    decoded = S.decode(read, oversample)
    for name, values in decoded.items():
        np.testing.assert_allclose(read[name], values, rtol=5.01e-9, atol=1e-12,
                                   err_msg=name)  # '%.9g' rounding


def test_cli_writes_a_readable_session(tmp_path):
    path = tmp_path / 'cli.csv'
    env = dict(os.environ, PYTHONPATH=os.path.abspath(SCRIPTS))
    subprocess.run([sys.executable, '-m', 'armpose.simulate', '--scenario', 'slow',
                    '--duration', '0.5', '--seed', '3', '--output', str(path),
                    '--handle-offset', '0,1,0,0', '--oversample', '2'],
                   check=True, env=env, capture_output=True)
    read = session.read_session(path, required=session.SESSION_COLUMNS + session.TRUTH_COLUMNS)
    assert len(read['t']) == 501
    assert session.comment_fields(read.comments, 'adc')['oversample'] == '2'
    assert session.comment_fields(read.comments, 'geometry')['handle_offset'] == '0,1,0,0'


# --- physical truth -----------------------------------------------------------------------

def test_two_point_gravity_is_exact(ideal_wall):
    """Eq 5 with L = -d cancels the dynamic terms, even through impacts."""
    f_a, f_b = vectors(ideal_wall, 'acc_a_'), vectors(ideal_wall, 'acc_b_')
    l_a, l_b = -S.ACCEL_A_M, -S.ACCEL_B_M
    gravity = (l_a * f_b - l_b * f_a) / (l_a - l_b)
    qs = np.stack([ideal_wall[f'true_qs{i}'] for i in range(4)], axis=-1)
    expected = Q.rotate_inverse(qs, [0.0, 0.0, G])
    assert np.max(np.abs(gravity - expected)) < 1e-9
    # ... while each point alone is far from gravity: the test is not vacuous.
    assert np.max(np.linalg.norm(f_b - expected, axis=-1)) > 3 * G


def test_specific_force_matches_paper_eq4(ideal_wall):
    """Eq 4 is exact for an on-axis point (DESIGN.md 2.4) with L = -d."""
    t = ideal_wall['t']
    theta, rate, acceleration = S.session_trajectory('wall', 3.0, 11).evaluate(t)
    np.testing.assert_array_equal(theta[:, 0], ideal_wall['true_theta1'])
    s2, c2, s3, c3 = np.sin(theta[:, 1]), np.cos(theta[:, 1]), np.sin(theta[:, 2]), np.cos(theta[:, 2])
    s22 = np.sin(2 * theta[:, 1])
    d1, d2, a1, a2 = rate[:, 0], rate[:, 1], acceleration[:, 0], acceleration[:, 1]
    for point, distance in [('a', S.ACCEL_A_M), ('b', S.ACCEL_B_M)]:
        L = -distance
        first = 0.5 * d1 ** 2 * s22 - a2
        second = 2 * d1 * d2 * c2 + a1 * s2
        eq4 = np.stack([G * s2 * s3 + L * (first * s3 + second * c3),
                        G * s2 * c3 + L * (first * c3 - second * s3),
                        G * c2 - L * (d1 ** 2 * s2 ** 2 + d2 ** 2)], axis=-1)
        assert np.max(np.abs(vectors(ideal_wall, f'acc_{point}_') - eq4)) < 1e-9


@pytest.mark.parametrize('scenario', ['slow', 'wall'])
def test_body_rate_is_the_quaternion_rate(scenario):
    """Omega_b = 2 vec(Q* dQ/dt), dQ/dt by central differences of step h = 2e-6 s.

    Truncation error h^2/6 |d3 Q/dt3|: the stop's angular jerk reaches v * 5.8 / T_stop^2 ~
    1e5 rad/s^3, i.e. ~1e-7 rad/s; rounding ~ eps / h ~ 1e-10.
    """
    trajectory = S.build_trajectory(scenario, 4.0, 21)
    t = np.arange(0.0, 4.0, 1e-3)
    h = 2e-6

    def qs(times):
        return kinematics.zxz_to_quat(trajectory.evaluate(times)[0][:, :3])

    theta, rate, _ = trajectory.evaluate(t)
    dq = (qs(t + h) - qs(t - h)) / (2 * h)
    finite = 2.0 * Q.multiply(Q.conjugate(qs(t)), dq)[:, 1:]
    analytic = S.body_rate(theta, rate)
    assert np.max(np.abs(finite - analytic)) < 1e-6
    assert np.max(np.abs(analytic)) > 0.5


@pytest.mark.parametrize('scenario', ['fast', 'wall'])
def test_trajectory_derivatives_are_consistent(scenario):
    """Analytic rate and acceleration equal central differences (h = 1e-6 s): this also proves
    there are no jumps in position or rate, i.e. no infinite accelerations."""
    trajectory = S.build_trajectory(scenario, 6.0, 9)
    t = np.arange(0.0, 6.0, 1e-4)
    h = 1e-6
    theta_p, rate_p, _ = trajectory.evaluate(t + h)
    theta_m, rate_m, _ = trajectory.evaluate(t - h)
    _, rate, acceleration = trajectory.evaluate(t)
    assert np.max(np.abs((theta_p - theta_m) / (2 * h) - rate)) < 1e-6
    # Jerk steps (end of a minimum-jerk half-approach) leave an O(h * jerk) error.
    assert np.max(np.abs((rate_p - rate_m) / (2 * h) - acceleration)) < 1e-2
    assert np.max(np.abs(acceleration)) > 10.0


def test_joint_ranges_are_respected():
    limits = np.deg2rad(S.JOINT_RANGES_DEG)
    for scenario in ('slow', 'fast', 'wall'):
        for seed in range(1, 6):
            trajectory = S.build_trajectory(scenario, 20.0, seed)
            theta = trajectory.evaluate(np.arange(0.0, 20.0, 1e-3))[0]
            assert np.all(theta >= limits[:, 0]) and np.all(theta <= limits[:, 1]), \
                (scenario, seed)
            # The ranges are used, not just respected.
            assert np.all(np.ptp(theta, axis=0) > np.deg2rad(10)), (scenario, seed)


def test_handle_offset_and_ideal_robot():
    offset = Q.normalise(np.array([0.9, 0.1, -0.3, 0.2]))
    columns = S.simulate('slow', 1.0, 6, ideal=True, handle_offset=offset)
    hand_r = vectors(columns, 'hand_q', '0123')
    hand_h = vectors(columns, 'true_hand_q', '0123')
    theta = np.stack([columns[f'true_theta{i}'] for i in range(1, 8)], axis=-1)
    _, _, _, qh, _, wrist = kinematics.forward(theta, S.UPPER_ARM_M, S.FOREARM_M)
    np.testing.assert_allclose(Q.multiply(hand_r, offset), qh, atol=1e-12)
    np.testing.assert_allclose(hand_h, qh, atol=1e-15)
    np.testing.assert_allclose(vectors(columns, 'wrist_'), wrist, atol=1e-15)
    assert np.min(Q.angle_between(hand_r, hand_h)) > 0.5


# --- sensor and ADC models ----------------------------------------------------------------

def test_adc_golden_values():
    """0 g and 0 deg/s at a 2.5 V REF: 2.5 V * 2/3 / 3.3 V * 4096 = 2068.69 -> code 2068."""
    counts = S.encode(np.zeros(3), np.zeros(3), np.zeros(3), oversample=4)
    for name in S.ADC_COLUMNS:
        assert counts[name] == 4 * 2068, name
    # +1 g on the z chip: 3.5 V -> 2896.16 -> 2896.
    counts = S.encode([0.0, 0.0, G], np.zeros(3), np.zeros(3), oversample=1)
    assert counts['adc_acc_a_z'] == 2896


def test_decode_inverts_encode_within_half_an_lsb():
    rng = np.random.default_rng(0)
    n = 20000
    acc_a = rng.uniform(-1.7, 1.7, (n, 3)) * G
    acc_b = rng.uniform(-1.7, 1.7, (n, 3)) * G
    gyro = np.deg2rad(rng.uniform(-150, 150, (n, 3)))
    ref_v = 2.5 + rng.uniform(-5e-3, 5e-3, (n, 3))
    for oversample in (1, 4):
        decoded = S.decode(S.encode(acc_a, acc_b, gyro, oversample, ref_v), oversample)
        for point, truth in [('a', acc_a), ('b', acc_b)]:
            error = np.abs(vectors(decoded, f'acc_{point}_') - truth)
            assert error.max() <= 0.5 * ACCEL_LSB * (1 + 1e-9)
            assert error.max() > 0.4 * ACCEL_LSB
        # Rate error: (dV_rate - (V_rate / V_ref) dV_ref) / S with |dV| <= LSB / 2 each.
        v_rate = S.gyro_volts(gyro, ref_v)
        bound = 0.5 * VOLT_LSB * (1 + v_rate / ref_v) / S.GYRO_SENSITIVITY_V_PER_DPS
        error = np.abs(np.rad2deg(vectors(decoded, 'gyro_') - gyro))
        assert np.all(error <= bound * (1 + 1e-9))
        # ... which is within about one LSB of the rate output (0.097 deg/s).
        assert error.max() < 1.4 * VOLT_LSB / S.GYRO_SENSITIVITY_V_PER_DPS
    exact = S.decode(S.encode(acc_a, acc_b, gyro, 4, ref_v, quantise=False), 4)
    np.testing.assert_allclose(vectors(exact, 'acc_a_'), acc_a, atol=1e-12)
    np.testing.assert_allclose(vectors(exact, 'gyro_'), gyro, atol=1e-14)


def test_lowpass_is_exact_for_a_ramp_and_matches_the_plain_recursion():
    rate, cutoff = 10_000.0, 50.0
    tau = 1.0 / (2 * np.pi * cutoff)
    t = np.arange(1, 3001) / rate
    y = S.first_order_lowpass(t, cutoff, rate, 0.0)
    np.testing.assert_allclose(y, t - tau * (1 - np.exp(-t / tau)), atol=1e-14)

    x = np.random.default_rng(1).normal(size=(1000, 3))
    h = 2 * np.pi * cutoff / rate
    a = np.exp(-h)
    state, previous, expected = np.full(3, 0.3), np.full(3, 0.3), []
    for sample in x:
        state = a * state + (1 - (1 - a) / h) * sample + ((1 - a) / h - a) * previous
        previous = sample
        expected.append(state)
    np.testing.assert_allclose(S.first_order_lowpass(x, cutoff, rate, 0.3), expected,
                               atol=1e-13)


def test_static_noise_levels(static):
    """Noise rms of the datasheet densities through the output filters, n sqrt(pi fc / 2),
    plus the ADC: per-conversion noise 0.5 LSB and floor error (<= 1/12 LSB^2), averaged
    over 4 conversions. 20 s gives ~2500 independent samples: +-1.5 % on an rms."""
    def band(analog_var, lsb, chips):
        low = analog_var + 0.25 / 4 * lsb ** 2 / chips
        high = analog_var + (0.25 / 4 + 1 / 12) * lsb ** 2 / chips
        return 0.96 * np.sqrt(low), 1.04 * np.sqrt(high)

    accel_var = (S.ACCEL_NOISE_G_RTHZ * G) ** 2 * np.pi * S.ACCEL_FILTER_HZ / 2
    for name, chips in [('acc_a_x', 2), ('acc_a_y', 1), ('acc_b_z', 1), ('acc_b_x', 2)]:
        error = static[name] - static['true_' + name]
        low, high = band(accel_var / chips, ACCEL_LSB, chips)
        assert low < np.std(error) < high, (name, np.std(error), low, high)
        assert abs(np.mean(error)) < 1e-3, name
    gyro_var = np.deg2rad(S.GYRO_NOISE_DPS_RTHZ) ** 2 * np.pi * S.GYRO_FILTER_HZ / 2
    rate_lsb = np.deg2rad(VOLT_LSB / S.GYRO_SENSITIVITY_V_PER_DPS)
    for axis in 'xyz':
        error = static['gyro_' + axis] - static['true_gyro_' + axis]
        # Rate and REF are both converted: twice the ADC share.
        low, high = band(gyro_var, rate_lsb * np.sqrt(2), 1)
        assert low < np.std(error) < high, (axis, np.std(error), low, high)
        bias = static['true_bias_' + axis]
        assert np.ptp(bias) == 0 and abs(bias[0]) <= S.GYRO_BIAS_RAD_S
        assert abs(np.mean(error) - bias[0]) < 5e-4


def test_robot_noise_levels(static):
    wrist_error = vectors(static, 'wrist_') - vectors(static, 'true_wrist_')
    assert 0.97e-4 < np.std(wrist_error) < 1.03e-4
    angle = Q.angle_between(vectors(static, 'hand_q', '0123'),
                            vectors(static, 'true_hand_q', '0123'))
    # Three Gaussian axes of sigma: the rotation angle has rms sqrt(3) sigma.
    expected = np.sqrt(3) * S.HAND_NOISE_RAD
    assert 0.97 * expected < np.sqrt(np.mean(angle ** 2)) < 1.03 * expected


def test_biases_differ_between_seeds():
    biases = [S.simulate('static', 0.01, seed)['true_bias_x'][0] for seed in (1, 2, 3)]
    assert len(set(biases)) == 3


# --- scenarios ----------------------------------------------------------------------------

def test_wall_saturates_the_accelerometers(wall):
    limit = S.ACCEL_RANGE_G * G
    true_b = vectors(wall, 'true_acc_b_')
    peak = np.max(np.linalg.norm(true_b, axis=-1))
    assert 4 * G < peak < 8.5 * G
    assert np.any(np.abs(true_b) > limit)
    measured = np.concatenate([vectors(wall, 'acc_a_'), vectors(wall, 'acc_b_')], axis=-1)
    # Clipped before the filter: the output reaches the range but never exceeds it by more
    # than noise (~5 sigma of 0.01 m/s^2).
    assert np.max(np.abs(measured)) > limit - 0.3
    assert np.max(np.abs(measured)) < limit + 0.06
    adc = np.stack([wall['adc_acc_b_' + n] for n in ('x', 'y', 'z', 'x2')], axis=-1) / 4
    saturated_code = (0.5 * S.SUPPLY_V + S.ACCEL_RANGE_G) * S.ADC_DIVIDER / S.ADC_VREF_V * 4096
    assert np.max(adc) > saturated_code - 30


def test_wall_ringing_frequency(wall):
    """The measured gyro after each impact oscillates at the drawn 10-16 Hz: count its zero
    crossings (spaced exactly half a period for exp(-t/d) (w cos - sin / d)) after the stop."""
    fields = session.comment_fields(wall.comments, 'impacts')
    hits = [float(v) for v in fields['t_s'].split(',')]
    drawn = [float(v) for v in fields['frequency_hz'].split(',')]
    t = wall['t']
    gyro = vectors(wall, 'gyro_')
    checked = 0
    for hit, frequency in zip(hits, drawn):
        window = (t > hit + 0.03) & (t < hit + 0.2)
        if hit + 0.2 > t[-1]:
            continue
        samples = gyro[window] - np.mean(gyro[window], axis=0)
        direction = np.linalg.svd(samples, full_matrices=False)[2][0]
        signal = gyro[window] @ direction
        index = np.nonzero(np.sign(signal[1:]) != np.sign(signal[:-1]))[0]
        crossings = t[window][index] - signal[index] * 1e-3 / (signal[index + 1] - signal[index])
        measured = (len(crossings) - 1) / (2 * (crossings[-1] - crossings[0]))
        assert 10.0 <= measured <= 16.0
        assert abs(measured / frequency - 1) < 0.03
        checked += 1
    assert checked >= 2


def test_fast_gyro_rates_stay_mostly_in_range():
    columns = S.simulate('fast', 8.0, 2)
    rate = vectors(columns, 'true_gyro_')
    assert np.max(np.linalg.norm(rate, axis=-1)) > 1.5      # fast indeed
    in_range = np.abs(vectors(columns, 'gyro_')) < np.deg2rad(S.GYRO_RANGE_DPS) - 0.02
    assert np.mean(np.all(in_range, axis=-1)) > 0.99


def test_slow_is_slow():
    columns = S.simulate('slow', 8.0, 2, ideal=True)
    assert np.max(np.linalg.norm(vectors(columns, 'true_gyro_'), axis=-1)) < 1.05
    assert np.max(np.linalg.norm(vectors(columns, 'acc_b_'), axis=-1)) < 1.1 * G


# --- analog chain: exactness, filter lag, quantisation ------------------------------------

GYRO_TAU = 1.0 / (2 * np.pi * S.GYRO_FILTER_HZ)
ACCEL_TAU = 1.0 / (2 * np.pi * S.ACCEL_FILTER_HZ)
ACCEL_NAMES = [f'acc_{p}_{a}' for p in 'ab' for a in 'xyz']
RATE_LSB = np.deg2rad(VOLT_LSB / S.GYRO_SENSITIVITY_V_PER_DPS)     # 1.69e-3 rad/s


def analog_truth(columns, name):
    """What a perfect (unfiltered, noiseless, unquantised) front end reports for a column."""
    if name.startswith('gyro_'):
        return columns['true_' + name] + columns['true_bias_' + name[-1]]
    return columns['true_' + name]


def rest_to_rest_window(columns, start_s=2.0, settled_s=0.1):
    """Sample range from the first to the last rest instant after start_s: the true rate has
    been exactly zero for settled_s (many filter time constants), so the filtered outputs are
    at their rest values at both ends and a pure lag has zero mean error over the window."""
    moving = np.linalg.norm(vectors(columns, 'true_gyro_'), axis=-1) > 0
    settled = int(round(settled_s * S.OUTPUT_RATE_HZ))
    recent = np.convolve(moving, np.ones(settled + 1), mode='full')[:len(moving)]
    rest = np.nonzero((recent == 0) & (columns['t'] >= start_s))[0]
    return rest[0], rest[-1] + 1


@pytest.fixture(scope='module')
def slow_unfiltered_exact():
    return S.simulate('slow', 20.0, 2, filters=False, noise=False, quantise=False)


@pytest.fixture(scope='module')
def slow_filtered_exact():
    return S.simulate('slow', 20.0, 2, noise=False, quantise=False)


def test_filters_off_runs_the_full_session():
    """Regression: this call was reported to raise IndexError (index 20001, size 20001)."""
    columns = S.simulate('slow', 20, 2, filters=False)
    assert len(columns['t']) == 20001 and columns['t'][-1] == 20.0
    assert 'filters=0' in columns.comments[1]
    decoded = S.decode(columns, 4)
    for name, values in decoded.items():
        np.testing.assert_array_equal(columns[name], values, err_msg=name)
        assert len(columns['true_' + name]) == 20001


def test_unfiltered_noise_free_unquantised_is_the_truth(slow_unfiltered_exact):
    """No filter, noise or ADC: the SI columns are the true rate + bias and the true specific
    force at the sample instants (any sample/truth time offset would show here)."""
    columns = slow_unfiltered_exact
    assert not any(name.startswith('adc_') for name in columns)
    for name in ['gyro_' + a for a in 'xyz'] + ACCEL_NAMES:
        np.testing.assert_allclose(columns[name], analog_truth(columns, name), rtol=0,
                                   atol=1e-9, err_msg=name)
    assert np.min(np.abs(vectors(columns, 'true_bias_')[0])) > 1e-3       # bias is applied
    assert np.max(np.abs(vectors(columns, 'true_gyro_'))) > 0.5           # and it moves


def test_output_filters_only_lag(slow_filtered_exact):
    """With the filters on (no noise, no ADC) the error is the first-order lag and nothing
    else: y - x = -tau dy/dt at every sample (a DC gain error, a wrong tau or a sample instant
    one 10 kHz substep off would leave 3e-5 rad/s / 1e-4 m/s^2 rms here), so its mean over
    [t1, t2] is -tau (y(t2) - y(t1)) / (t2 - t1). From rest to rest that is zero for the gyros
    (both ends read the bias); the accelerometers' rest readings differ between postures."""
    columns = slow_filtered_exact
    t = columns['t']
    lo, hi = rest_to_rest_window(columns)
    assert t[hi - 1] - t[lo] > 12.0
    assert np.max(np.abs(vectors(columns, 'true_gyro_')[lo:hi])) > 0.5

    def lag_mean(y, window):
        return -tau * (y[window][-1] - y[window][0]) / (t[window][-1] - t[window][0])

    for name, tau, pointwise in ([('gyro_' + a, GYRO_TAU, 1e-6) for a in 'xyz']
                                 + [(n, ACCEL_TAU, 2e-5) for n in ACCEL_NAMES]):
        y = columns[name]
        error = y - analog_truth(columns, name)
        residual = (error + tau * np.gradient(y, t))[5:-5]
        assert np.sqrt(np.mean(residual ** 2)) < pointwise, name
        for window in (t >= 2.0, slice(lo, hi)):
            assert abs(np.mean(error[window]) - lag_mean(y, window)) < 1e-6, name
        if name.startswith('gyro_'):
            assert abs(np.mean(error[lo:hi])) < 5e-5, name
            assert abs(np.mean(error[lo:hi])) < 1e-6, name    # in fact far below the bar


def test_noise_free_quantisation_is_undithered(slow_filtered_exact):
    """noise=False also drops the ADC's conversion noise: each constant input keeps a fixed
    quantisation error. The constant REF pin then shifts every decoded rate by
    -K dref / ref (up to half an LSB, 8.5e-4 rad/s), in motion as at rest; at rest the rate
    channel's own fixed error adds to it. This is the motion-dependent 'bias error' of
    noise-free quantised sessions, not an analog-chain error."""
    quantised = S.simulate('slow', 20.0, 2, noise=False)
    exact = slow_filtered_exact
    ref_v = np.array([float(v) for v in
                      session.comment_fields(quantised.comments, 'gyro')['ref_v'].split(',')])
    bias = vectors(quantised, 'true_bias_')[0]
    rest = quantised['t'] < S.INITIAL_HOLD_S
    at_rest = S.decode(S.encode(np.zeros(3), np.zeros(3), bias, 4, ref_v), 4)
    ref_code = ref_v * S.ADC_DIVIDER / S.ADC_VREF_V * S.ADC_FULL_SCALE
    ref_error = np.floor(ref_code) + 0.5 - ref_code                    # codes, fixed
    k = np.deg2rad(S.GYRO_REF_V / S.GYRO_SENSITIVITY_V_PER_DPS)
    lo, hi = rest_to_rest_window(exact)
    for i, axis in enumerate('xyz'):
        difference = quantised['gyro_' + axis] - exact['gyro_' + axis]
        np.testing.assert_allclose(difference[rest], at_rest['gyro_' + axis] - bias[i],
                                   atol=1e-7, err_msg=axis)
        ref_offset = -k * ref_error[i] / (np.floor(ref_code[i]) + 0.5)
        assert abs(np.mean(difference[lo:hi]) - ref_offset) < 0.1 * RATE_LSB, axis
    # Seed 2 is the reported case: y's REF error is 0.42 LSB, hidden at rest by the rate
    # channel's 0.42 LSB, but -7e-4 rad/s in motion.
    assert abs(ref_error[1]) > 0.4


def test_adc_noise_dithers_the_quantisation_away():
    """With noise on, the ADC's share of the mean error over motion (same seed with and
    without quantisation: same sensor noise) is far below half an LSB: no rate offset
    (< 3e-5 rad/s, vs up to 8.5e-4 undithered) and no accelerometer offset."""
    quantised = S.simulate('slow', 20.0, 2)
    exact = S.simulate('slow', 20.0, 2, quantise=False)
    lo, hi = rest_to_rest_window(exact)
    for axis in 'xyz':
        difference = quantised['gyro_' + axis] - exact['gyro_' + axis]
        assert abs(np.mean(difference[lo:hi])) < 3e-5, axis
    for name in ACCEL_NAMES:
        difference = quantised[name] - exact[name]
        assert abs(np.mean(difference[lo:hi])) < 2e-4, name      # 0.017 LSB
