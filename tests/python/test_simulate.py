"""Simulator: reproducibility, physical truth, sensor and ADC models, scenario properties."""
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import reference_scripts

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
    """Eq 4 is exact for an on-axis point (docs/method.md) with L = -d."""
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


# --- a real patient's mounting ------------------------------------------------------------

# The last commit before the patient model: its simulator wrote the bytes every default
# run must still write.
REFERENCE_COMMIT = 'c55fd8dd934fa699a3531906118ad2a220bcb296'
# SHA-256 of session files that simulator wrote (write_session of simulate(...)), so the
# check holds without the repository's history too.
REFERENCE_DIGESTS = [
    (('fast', 0.3, 3), {}, 'd4d0e2133f18d0b8112e2ddfb3e5fe806ab03f092e21ac9cedb551876b20f663'),
    (('fast', 0.3, 3), dict(shoulder=(0.0, 0.0, 0.0), mount=(1.0, 0.0, 0.0, 0.0),
                            accel_a_pos=(0.0, 0.0, -0.1), accel_b_pos=(0.0, 0.0, -0.22),
                            shoulder_motion_m=0.0, rest_start_s=0.0),
     'd4d0e2133f18d0b8112e2ddfb3e5fe806ab03f092e21ac9cedb551876b20f663'),
    (('wall', 0.4, 1), dict(ideal=True, handle_offset=(0.9, 0.1, 0.0, 0.0), oversample=2),
     'a5d13bf3e86eedfc0eb7c1a4f5c11093d479743ba3ee925799bad4f45e97876b'),
    (('static', 0.2, 2), dict(upper_arm=0.32, forearm=0.25, accel_a=0.08, accel_b=0.2),
     '95b3ce180e9a8bad3a4aa7c818826fb7444aac7b035665905c70fd5c828ce1b6'),
    (('slow', 0.3, 5), dict(noise=False, quantise=False),
     '73223540a6cfeac0f0469722ce7cada4c9466378cfb165ac8a6602ca838041b1'),
]
# A patient with every new parameter away from its default.
MOUNTED = dict(shoulder=(0.02, 0.05, -0.01), mount=tuple(Q.exp_rotation(np.deg2rad([5, -8, 12]))),
               accel_a_pos=(0.03, 0.01, -0.1), accel_b_pos=(0.04, -0.02, -0.22),
               slip_time=1.3, slip_rotation=(3.0, -4.0, 10.0), shoulder_motion_m=0.02)


def second_derivative(f, t, h):
    """Fourth-order central second difference of f (array function of time)."""
    return (-f(t + 2 * h) + 16 * f(t + h) - 30 * f(t) + 16 * f(t - h) - f(t - 2 * h)) / (12 * h * h)


def first_derivative(f, t, h):
    return (-f(t + 2 * h) + 8 * f(t + h) - 8 * f(t - h) + f(t - 2 * h)) / (12 * h)


def away_from(t, instants, margin):
    """Samples farther than margin from every instant (jerk steps spoil differences there)."""
    return np.min(np.abs(t[:, None] - np.asarray(instants)[None, :]), axis=1) > margin


def jerk_steps(trajectory):
    return [s.t0 for s in trajectory.segments] + [s.t_end for s in trajectory.segments]


@pytest.mark.parametrize('digest_case', range(len(REFERENCE_DIGESTS)))
def test_default_mounting_writes_the_bytes_it_always_wrote(tmp_path, digest_case):
    import hashlib
    args, kwargs, digest = REFERENCE_DIGESTS[digest_case]
    columns = S.simulate(*args, **kwargs)
    path = tmp_path / 's.csv'
    session.write_session(path, columns, columns.comments)
    # A mismatch with test_defaults_match_the_reference_commit passing means numpy or libm
    # changed the last bits, not the simulator.
    assert hashlib.sha256(path.read_bytes()).hexdigest() == digest


def test_defaults_match_the_reference_commit(tmp_path):
    """The command line of the reference commit's simulator and of today's write the same
    file, with the new options absent or at their defaults."""
    old = reference_scripts(tmp_path, REFERENCE_COMMIT,
                            ('simulate', 'kinematics', 'quat', 'session'))
    common = ['--scenario', 'fast', '--duration', '2', '--seed', '3', '--accel-a', '0.09']
    runs = {'old': (old, []),
            'new': (os.path.abspath(SCRIPTS), []),
            'new_explicit': (os.path.abspath(SCRIPTS),
                             ['--shoulder', '0,0,0', '--mount', '1,0,0,0', '--accel-b-pos',
                              '0,0,-0.22', '--shoulder-motion', '0', '--rest-start', '0'])}
    written = {}
    for name, (path, extra) in runs.items():
        output = tmp_path / f'{name}.csv'
        subprocess.run([sys.executable, '-m', 'armpose.simulate', *common, *extra,
                        '--output', str(output)], check=True, capture_output=True,
                       env=dict(os.environ, PYTHONPATH=str(path)))
        written[name] = output.read_bytes()
    assert written['new'] == written['old']
    assert written['new_explicit'] == written['old']


def test_body_rate_derivative_matches_finite_differences():
    trajectory = S.build_trajectory('fast', 6.0, 9)
    t = np.arange(0.0, 6.0, 1e-3)
    h = 1e-4
    theta, rate, acceleration = trajectory.evaluate(t)

    def omega(times):
        return S.body_rate(*trajectory.evaluate(times)[:2])

    analytic = S.body_rate_derivative(theta, rate, acceleration)
    keep = away_from(t, jerk_steps(trajectory), 2.5 * h)
    # h^4 truncation and 18 eps |omega| / (12 h) rounding are both below 1e-10 rad/s^2; a
    # missing product term would leave ~|rate|^2 ~ 1 rad/s^2.
    assert np.max(np.abs(first_derivative(omega, t, h) - analytic)[keep]) < 1e-7
    assert np.max(np.abs(analytic)) > 5.0


def test_off_axis_point_acceleration_matches_finite_differences():
    """R^T d2/dt2 (R p) = alpha x p + omega x (omega x p) for a point fixed on the arm."""
    trajectory = S.build_trajectory('fast', 4.0, 5)
    t = np.arange(0.0, 4.0, 1e-3)
    h = 1e-3
    p = np.array([0.035, -0.02, -0.15])
    theta, rate, acceleration = trajectory.evaluate(t)
    qs = kinematics.zxz_to_quat(theta[:, :3])
    omega = S.body_rate(theta, rate)
    alpha = S.body_rate_derivative(theta, rate, acceleration)

    def position(times):
        return Q.rotate(kinematics.zxz_to_quat(trajectory.evaluate(times)[0][:, :3]), p)

    finite = Q.rotate_inverse(qs, second_derivative(position, t, h))
    analytic = S.relative_point_acceleration(omega, alpha, p)
    keep = away_from(t, jerk_steps(trajectory), 2.5 * h)
    # Fourth-order differences at h = 1 ms: truncation ~h^4 |x^(6)| / 90 and rounding
    # ~64 eps |x| / (12 h^2) ~ 2e-10 m/s^2; dropping the tangential or the centripetal term
    # of the 2.4 cm off-axis part would leave > 0.05 m/s^2.
    assert np.max(np.abs(finite - analytic)[keep]) < 1e-7
    off_axis = np.array([p[0], p[1], 0.0])
    assert np.max(np.linalg.norm(np.cross(alpha, off_axis), axis=-1)) > 0.2
    # On the axis the general formula and eq 4's closed form are the same force.
    on_axis = S.point_specific_force(qs, omega, alpha, [0.0, 0.0, -0.22])
    closed = S.specific_force(qs, S.humeral_axis_acceleration(theta, rate, acceleration), 0.22)
    np.testing.assert_allclose(on_axis, closed, rtol=0, atol=1e-12)


def test_readings_are_the_board_moving_with_the_arm():
    """Every new parameter at once (shoulder offset and motion, turned board, off-axis points,
    a slip): the noise-free readings are what the board's attitude q_b = Q_s * mount(t) and
    its points' robot-frame positions c(t) + R(Q_s) p(t) imply, by finite differences."""
    duration = 3.0
    columns = S.simulate('fast', duration, 4, ideal=True, **MOUNTED)
    mounting = S.check_mounting(duration, **MOUNTED)
    trajectory = S.session_trajectory('fast', duration, 4)
    t = columns['t']

    def attitude(times):
        theta = trajectory.evaluate(times)[0]
        return Q.multiply(kinematics.zxz_to_quat(theta[:, :3]), mounting.mount_at(times))

    def point(index):
        def position(times):
            theta, rate, acceleration = trajectory.evaluate(times)
            centre = mounting.shoulder + S.shoulder_motion(theta, rate, acceleration,
                                                           mounting.motion)[0]
            p = mounting.slip.point(times, mounting.points[index])[0]
            return centre + Q.rotate(kinematics.zxz_to_quat(theta[:, :3]), p)
        return position

    h = 1e-3
    slip_end = MOUNTED['slip_time'] + S.SLIP_DURATION_S
    keep = away_from(t, jerk_steps(trajectory) + [MOUNTED['slip_time'], slip_end], 2.5 * h)
    q_b = attitude(t)
    rate = 2.0 * Q.multiply(Q.conjugate(q_b), first_derivative(attitude, t, h))[:, 1:]
    # Same error budget as the point test (observed 1.3e-8 rad/s and 1e-8 m/s^2); a reading
    # in arm instead of board axes, or a slip without its own rate, is off by > 0.1.
    np.testing.assert_array_less(np.abs(vectors(columns, 'gyro_') - rate)[keep], 1e-7)
    for index, name in enumerate('ab'):
        acceleration = second_derivative(point(index), t, h)
        acceleration[:, 2] += G
        force = Q.rotate_inverse(q_b, acceleration)
        np.testing.assert_array_less(np.abs(vectors(columns, f'acc_{name}_') - force)[keep],
                                     1e-7)
    # The slip is a real motion of the board: its own rate reaches 1.9 rad/s.
    slipping = (t > MOUNTED['slip_time']) & (t < slip_end)
    own = np.linalg.norm(vectors(columns, 'gyro_')[slipping] - S.body_rate(
        *trajectory.evaluate(t[slipping])[:2]) @ np.eye(3), axis=-1)
    assert np.max(own) > 1.0


def test_ninety_degree_mounts_permute_the_readings():
    """R(mount) = Rz(90): v_board = Rz^T v_arm = (y, -x, z); Rx(90): (x, z, -y). The bias
    stays the chip's own, in board axes."""
    plain = S.simulate('fast', 1.0, 4, ideal=True)
    half = np.sqrt(0.5)
    for mount, order, sign in [((half, 0.0, 0.0, half), (1, 0, 2), (1, -1, 1)),
                               ((half, half, 0.0, 0.0), (0, 2, 1), (1, 1, -1))]:
        turned = S.simulate('fast', 1.0, 4, ideal=True, mount=mount)
        for prefix in ('gyro_', 'acc_a_', 'acc_b_', 'true_gyro_', 'true_acc_a_'):
            expected = vectors(plain, prefix)[:, order] * np.array(sign)
            # sqrt(0.5) is not exact: R(mount)'s zeros and ones are off by up to 2.2e-16,
            # on readings below 17 m/s^2 (three terms): < 2e-14 (observed 1.2e-14).
            np.testing.assert_allclose(vectors(turned, prefix), expected, rtol=0, atol=2e-14,
                                       err_msg=prefix)
        assert np.max(np.abs(vectors(plain, 'gyro_'))) > 1.0     # not a trivial signal
        for name in ('wrist_x', 'hand_q0', 'true_qs1', 'true_theta2'):
            np.testing.assert_array_equal(turned[name], plain[name])
    biased = S.simulate('slow', 0.5, 4, ideal=True, bias=True, mount=(half, 0.0, 0.0, half))
    np.testing.assert_allclose(vectors(biased, 'gyro_') - vectors(biased, 'true_gyro_'),
                               vectors(biased, 'true_bias_'), rtol=0, atol=1e-15)


def test_shoulder_offset_moves_the_wrist_and_nothing_else():
    plain = S.simulate('slow', 1.0, 6, ideal=True)
    offset = np.array([0.02, 0.05, -0.01])
    moved = S.simulate('slow', 1.0, 6, ideal=True, shoulder=offset)
    for prefix in ('wrist_', 'true_wrist_'):
        np.testing.assert_allclose(vectors(moved, prefix) - vectors(plain, prefix),
                                   np.broadcast_to(offset, (1001, 3)), rtol=0, atol=1e-16)
    for name in S.GYRO_CHANNELS + ACCEL_NAMES + ['hand_q0', 'hand_q3', 'true_qs2']:
        np.testing.assert_array_equal(moved[name], plain[name], err_msg=name)


def test_shoulder_motion_follows_the_elevation():
    amplitude = 0.03
    columns = S.simulate('slow', 4.0, 2, ideal=True, shoulder=(0.01, 0.0, 0.0),
                         shoulder_motion_m=amplitude)
    theta = np.stack([columns[f'true_theta{i}'] for i in range(1, 8)], axis=-1)
    expected = (np.array([0.01, 0.0, 0.0])
                + amplitude * (1.0 - np.cos(theta[:, 1]))[:, None] * S.SHOULDER_MOTION_DIRECTION)
    centre = vectors(columns, 'true_shoulder_')
    np.testing.assert_allclose(centre, expected, rtol=0, atol=1e-16)
    _, _, _, _, _, wrist = kinematics.forward(theta, S.UPPER_ARM_M, S.FOREARM_M)
    np.testing.assert_allclose(vectors(columns, 'wrist_'), centre + wrist, rtol=0, atol=1e-16)
    # Up and medial (-y), centimetres over the slow scenario's elevations.
    lift = centre - centre[0]
    assert np.ptp(lift[:, 2]) > 0.005 and np.all(np.sign(lift[:, 1]) == -np.sign(lift[:, 2]))
    assert S.SHOULDER_MOTION_DIRECTION[2] > 0 > S.SHOULDER_MOTION_DIRECTION[1]


def test_slip_turns_the_board_once_and_the_truth_says_so(tmp_path):
    duration, when = 3.0, 1.3
    geometry = {k: v for k, v in MOUNTED.items() if not k.startswith('slip')}
    slipped = S.simulate('fast', duration, 4, ideal=True, **geometry, slip_time=when,
                         slip_rotation=MOUNTED['slip_rotation'])
    before = S.simulate('fast', duration, 4, ideal=True, **geometry)
    mounting = S.check_mounting(duration, **MOUNTED)
    mount_after, points_after = mounting.after_slip()
    after = S.simulate('fast', duration, 4, ideal=True,
                       **dict(geometry, mount=mount_after, accel_a_pos=points_after[0],
                              accel_b_pos=points_after[1]))
    t = slipped['t']
    names = S.GYRO_CHANNELS + ACCEL_NAMES
    for name in names:
        np.testing.assert_allclose(slipped[name][t <= when], before[name][t <= when],
                                   rtol=0, atol=1e-15, err_msg=name)
        done = t >= when + S.SLIP_DURATION_S
        np.testing.assert_allclose(slipped[name][done], after[name][done], rtol=0, atol=1e-12,
                                   err_msg=name)
        assert np.max(np.abs(after[name] - before[name])[done]) > 0.01, name
    # After the slip the mount is exp(r) * mount, and the board stayed rigid: its points keep
    # their board coordinates about the pivot.
    turn = Q.exp_rotation(np.deg2rad(MOUNTED['slip_rotation']))
    np.testing.assert_allclose(mount_after, Q.multiply(turn, mounting.mount), atol=1e-15)
    mount_t = vectors(slipped, 'true_mount_q', '0123')
    np.testing.assert_allclose(mount_t[-1], mount_after, rtol=0, atol=1e-16)
    np.testing.assert_array_equal(mount_t[0], mounting.mount)
    times = np.linspace(when - 0.05, when + 0.25, 61)
    for p in mounting.points:
        lever = mounting.slip.point(times, p)[0] - mounting.slip.pivot
        board = Q.rotate_inverse(mounting.mount_at(times), lever)
        np.testing.assert_allclose(board, np.broadcast_to(board[0], board.shape), atol=1e-16)
    path = tmp_path / 'slip.csv'
    session.write_session(path, slipped, slipped.comments)
    slip = S.truth_parameters(session.read_session(path).comments)['slip']
    assert slip['t_s'] == when and slip['duration_s'] == S.SLIP_DURATION_S
    np.testing.assert_array_equal(slip['mount_after'], mount_after)
    np.testing.assert_array_equal(slip['accel_b_m_after'], points_after[1])
    np.testing.assert_allclose(slip['rotation_deg'], MOUNTED['slip_rotation'], rtol=1e-15)


def test_truth_comments_round_trip(tmp_path):
    patient = S.patient(11)
    kwargs = dict(patient, shoulder_motion_m=0.015, slip_time=0.8,
                  slip_rotation=tuple(Q.exp_rotation(np.deg2rad([0.0, 2.0, 6.0]))),
                  rest_start_s=0.5)
    columns = S.simulate('slow', 1.5, 3, **kwargs)
    path = tmp_path / 'p.csv'
    session.write_session(path, columns, columns.comments)
    truth = S.truth_parameters(session.read_session(path).comments)
    mounting = S.check_mounting(1.5, patient['upper_arm'], **{
        k: v for k, v in kwargs.items() if k not in ('upper_arm', 'forearm', 'rest_start_s')})
    assert truth['upper_arm_m'] == patient['upper_arm']
    assert truth['forearm_m'] == patient['forearm']
    np.testing.assert_array_equal(truth['shoulder_m'], patient['shoulder'])
    np.testing.assert_array_equal(truth['mount'], mounting.mount)
    np.testing.assert_allclose(truth['mount'], patient['mount'], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(truth['accel_a_m'], patient['accel_a_pos'])
    np.testing.assert_array_equal(truth['accel_b_m'], patient['accel_b_pos'])
    assert truth['shoulder_motion_m'] == 0.015 and truth['rest_start_s'] == 0.5
    np.testing.assert_allclose(truth['slip']['rotation_deg'], [0.0, 2.0, 6.0], rtol=0,
                               atol=1e-12)
    np.testing.assert_allclose(truth['gyro_bias_radps'], vectors(columns, 'true_bias_')[0],
                               rtol=5e-9)
    # The reference mounting adds no line and reads back as the reference board.
    plain = S.simulate('slow', 0.1, 3)
    assert not [c for c in plain.comments if c.split(':')[0] in ('truth', 'slip', 'trajectory')]
    assert len(plain.comments) == 9
    reference = S.truth_parameters(plain.comments)
    np.testing.assert_array_equal(reference['shoulder_m'], [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(reference['mount'], [1.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(reference['accel_a_m'], [0.0, 0.0, -S.ACCEL_A_M])
    np.testing.assert_array_equal(reference['accel_b_m'], [0.0, 0.0, -S.ACCEL_B_M])
    assert reference['slip'] is None and reference['rest_start_s'] == 0.0
    assert S.truth_parameters(['something else']) is None


def test_patient_draws_stay_in_the_human_ranges():
    for seed in range(300):
        p = S.patient(seed)
        assert 0.22 <= p['upper_arm'] <= 0.38 and 0.20 <= p['forearm'] <= 0.33
        assert np.linalg.norm(p['shoulder']) <= 0.10
        assert np.rad2deg(Q.angle_between(p['mount'], [1.0, 0.0, 0.0, 0.0])) <= 15.0
        a, b = np.array(p['accel_a_pos']), np.array(p['accel_b_pos'])
        for point in (a, b):
            assert 0.02 <= np.hypot(point[0], point[1]) <= 0.06
        assert a[2] - b[2] == pytest.approx(0.12, abs=1e-15)
        assert -a[2] >= 0.05 and -b[2] <= p['upper_arm'] - 0.02
        S.check_mounting(1.0, p['upper_arm'], shoulder=p['shoulder'], mount=p['mount'],
                         accel_a_pos=a, accel_b_pos=b)
    assert S.patient(4) == S.patient(4) and S.patient(4) != S.patient(5)
    columns = S.simulate('fast', 0.2, 1, **S.patient(4))
    assert np.all(np.isfinite(vectors(columns, 'acc_b_')))


def test_rest_start_hangs_then_rises_into_the_scenario():
    rest, duration = 2.5, 8.0
    plain = S.session_trajectory('fast', duration, 6)
    rested = S.session_trajectory('fast', duration, 6, rest_start_s=rest)
    rise = rested.segments[0]
    t = np.arange(-0.05, duration, 1e-3)
    theta, rate, _ = rested.evaluate(t)
    hanging = t <= rest
    np.testing.assert_array_equal(theta[hanging, 1], np.deg2rad(S.REST_ELEVATION_DEG))
    assert np.all(rate[hanging] == 0.0)
    np.testing.assert_array_equal(theta[:, [0, 2, 3, 4, 5, 6]][t <= rise.t_end],
                                  np.broadcast_to(plain.start[[0, 2, 3, 4, 5, 6]],
                                                  (np.sum(t <= rise.t_end), 6)))
    peak = np.max(np.linalg.norm(S.body_rate(theta, rate)[t <= rise.t_end], axis=-1))
    assert 0.9 < peak <= S.REST_RISE_MAX_RATE
    later = t[t >= rise.t_end]
    np.testing.assert_allclose(rested.evaluate(later)[0],
                               plain.evaluate(later - rise.t_end)[0], rtol=0, atol=1e-12)
    columns = S.simulate('fast', duration, 6, ideal=True, rest_start_s=rest)
    at_rest = columns['t'] <= rest
    assert np.ptp(vectors(columns, 'acc_a_')[at_rest], axis=0).max() == 0.0
    fields = session.comment_fields(columns.comments, 'trajectory')
    assert float(fields['rest_start_s']) == rest and float(fields['rise_end_s']) == rise.t_end


@pytest.mark.parametrize('options, message', [
    (['--mount', '1,0,0,0.1'], '--mount: norm 1.00498756 is not 1'),
    (['--mount', '1,0,0'], 'expected Q0,Q1,Q2,Q3 (4 numbers)'),
    (['--shoulder', 'nan,0,0'], '--shoulder: every value must be finite'),
    (['--shoulder', '2,0,0'], "--shoulder: 2 m from the robot's origin, more than 1 m"),
    (['--accel-a-pos', '0,0,-0.4'], 'farther than the upper arm (0.3 m)'),
    (['--accel-b-pos', '0,0.02,0.05'], 'is not below the shoulder centre'),
    (['--accel-b-pos', '0.15,0,-0.2'], 'off the humeral axis, more than 0.1 m'),
    (['--accel-a', '0.1', '--accel-a-pos', '0,0,-0.1'], 'not allowed with argument --accel-a'),
    (['--slip-time', '1'], '--slip-time and --slip-deg go together'),
    (['--slip-deg', '0,0,5'], '--slip-time and --slip-deg go together'),
    (['--slip-time', '1.9', '--slip-deg', '0,0,5'], 'does not lie inside the 2 s session'),
    (['--slip-time', '1', '--slip-deg', '0,95,0'], 'a 95 deg slip is beyond 90 deg'),
    (['--slip-time', 'nan', '--slip-deg', '0,5,0'], '--slip-time: must be finite'),
    (['--shoulder-motion', '0.2'], '--shoulder-motion: 0.2 m is outside 0-0.05 m'),
    (['--shoulder-motion', '-0.01'], 'is outside 0-0.05 m'),
    (['--rest-start', 'nan'], '--rest-start: must be a finite number'),
])
def test_implausible_patients_are_refused(tmp_path, capsys, options, message):
    output = tmp_path / 'never.csv'
    with pytest.raises(SystemExit) as stop:
        S.main(['--scenario', 'fast', '--duration', '2', '--output', str(output), *options])
    assert stop.value.code == 2
    assert message in capsys.readouterr().err
    assert not output.exists()


def test_refusals_as_a_process_and_as_a_function(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.path.abspath(SCRIPTS))
    result = subprocess.run([sys.executable, '-m', 'armpose.simulate', '--scenario', 'fast',
                             '--duration', '1', '--output', str(tmp_path / 'x.csv'),
                             '--mount', '0.5,0.5,0.5,0.6'], env=env, capture_output=True,
                            text=True)
    assert result.returncode == 2 and '--mount: norm' in result.stderr
    with pytest.raises(ValueError, match='accel_b_pos: 0.35 m from the shoulder centre'):
        S.simulate('fast', 1.0, 1, accel_b_pos=(0.0, 0.0, -0.35))
    with pytest.raises(ValueError, match='accel_a and accel_a_pos both give point A'):
        S.simulate('fast', 1.0, 1, accel_a=0.1, accel_a_pos=(0.0, 0.0, -0.1))
    with pytest.raises(ValueError, match='slip_rotation: quaternion norm'):
        S.simulate('fast', 1.0, 1, slip_time=0.2, slip_rotation=(1.0, 0.1, 0.0, 0.0))
    with pytest.raises(ValueError, match='rest_start_s'):
        S.simulate('fast', 1.0, 1, rest_start_s=-1.0)
    # A negative first component is a value, not an option.
    S.main(['--scenario', 'static', '--duration', '0.01', '--output', str(tmp_path / 'ok.csv'),
            '--shoulder', '-0.03,0.02,0', '--accel-a-pos', '-0.02,0,-0.1'])
    truth = S.truth_parameters(session.read_session(tmp_path / 'ok.csv').comments)
    np.testing.assert_array_equal(truth['shoulder_m'], [-0.03, 0.02, 0.0])
    np.testing.assert_array_equal(truth['accel_a_m'], [-0.02, 0.0, -0.1])
