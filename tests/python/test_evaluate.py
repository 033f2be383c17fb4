"""Evaluation metrics on postures with known, constructed errors."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import reference_scripts

from armpose import evaluate as E
from armpose import kinematics
from armpose import quat as Q
from armpose import session
from armpose import simulate as S

SCRIPTS = os.path.join(os.path.dirname(__file__), '..', '..', 'scripts')


@pytest.fixture(scope='module')
def truth():
    return S.simulate('fast', 4.0, 2)


def perfect_posture(columns):
    theta = np.stack([columns[f'true_theta{i}'] for i in range(1, 8)], axis=-1)
    qs, qe, qw, _, _, _ = kinematics.forward(theta, S.UPPER_ARM_M, S.FOREARM_M)
    posture = {'t': columns['t'].copy()}
    for name, q in (('qs', qs), ('qe', qe), ('qw', qw)):
        posture.update({f'{name}{k}': q[:, k].copy() for k in range(4)})
    posture.update({f'theta{i + 1}': theta[:, i].copy() for i in range(7)})
    posture.update({f'bias_{a}': columns[f'true_bias_{a}'].copy() for a in 'xyz'})
    posture['flags'] = np.zeros(len(theta), dtype=np.int64)
    return posture


def test_truth_as_estimate_gives_zeros(truth):
    metrics = E.evaluate(truth, perfect_posture(truth))
    for joint in E.JOINTS:
        assert metrics['joint_rms_deg'][joint] == 0.0
        assert metrics['joint_max_deg'][joint] == 0.0
    for name in ('qs', 'qe', 'qw'):
        assert metrics[f'{name}_error_rms_deg'] < 1e-6     # angle_between of q and itself
        assert metrics[f'{name}_error_max_deg'] < 1e-6
    assert metrics['bias_error_rms_rad_s'] == 0.0
    assert metrics['bias_error_rms_components_rad_s'] == 0.0
    assert metrics['bias_settle_time_s'] == 0.0
    assert metrics['nonfinite_count'] == 0
    assert metrics['flag_counts'] == {} and metrics['flagged_samples'] == 0
    assert metrics['evaluated_samples'] == 2001            # t = 2.000 .. 4.000
    # A smooth, noiseless quaternion: only the ~h^2 q'' leak of the second difference.
    assert metrics['qs_highpass_noise'] < 1e-6


def test_known_errors(truth):
    posture = perfect_posture(truth)
    t = posture['t']
    # theta2 off by exactly 1 deg; theta5 off by 2 pi - 0.5 deg, i.e. -0.5 deg once wrapped.
    posture['theta2'] += np.deg2rad(1.0)
    posture['theta5'] += 2 * np.pi - np.deg2rad(0.5)
    # Q_s rotated by 0.3 deg about a body axis, and sign-flipped on every other sample.
    qs = np.stack([posture[f'qs{k}'] for k in range(4)], axis=-1)
    qs = Q.multiply(qs, Q.exp_rotation([0.0, np.deg2rad(0.3), 0.0]))
    qs[::2] *= -1
    posture.update({f'qs{k}': qs[:, k] for k in range(4)})
    # Bias error 0.01 rad/s on y until t = 1.234 s, then 1e-3 rad/s.
    posture['bias_y'] = posture['bias_y'] + np.where(t < 1.234 - 1e-9, 0.01, 1e-3)
    posture['flags'][:10] |= 1 << 0
    posture['flags'][5:8] |= 1 << 4
    metrics = E.evaluate(truth, posture, settle_s=2.0)
    assert metrics['joint_rms_deg']['theta2'] == pytest.approx(1.0, abs=1e-9)
    assert metrics['joint_rms_deg']['theta5'] == pytest.approx(0.5, abs=1e-9)
    assert metrics['joint_rms_deg']['theta1'] == 0.0
    assert metrics['qs_error_rms_deg'] == pytest.approx(0.3, abs=1e-9)
    assert metrics['qs_error_max_deg'] == pytest.approx(0.3, abs=1e-9)
    assert metrics['qe_error_rms_deg'] < 1e-6
    assert metrics['bias_error_rms_rad_s'] == pytest.approx(1e-3, abs=1e-12)
    # One axis of three in error: the RMS over the components is the norm's over sqrt(3).
    assert metrics['bias_error_rms_components_rad_s'] == pytest.approx(1e-3 / np.sqrt(3),
                                                                       abs=1e-12)
    assert metrics['bias_settle_time_s'] == pytest.approx(1.234, abs=1e-12)
    assert metrics['flag_counts'] == {0: 10, 4: 3}
    assert metrics['flag_fractions'][4] == pytest.approx(3 / len(t))
    assert metrics['flagged_samples'] == 10
    # The sign flips are undone before the high-pass.
    assert metrics['qs_highpass_noise'] < 1e-6


def test_highpass_noise_reports_white_noise_rms(truth):
    posture = perfect_posture(truth)
    rng = np.random.default_rng(3)
    sigma = 1e-4
    for k in range(4):
        posture[f'qs{k}'] = posture[f'qs{k}'] + rng.normal(0.0, sigma, len(posture['t']))
    value = E.evaluate(truth, posture)['qs_highpass_noise']
    # 8000 second differences (correlated over 3 samples): rms within a few percent.
    assert value == pytest.approx(sigma, rel=0.05)


def test_bias_that_never_settles_and_nonfinite_values(truth):
    posture = perfect_posture(truth)
    posture['bias_z'] = posture['bias_z'] + 0.005
    posture['theta3'][100:103] = np.nan
    posture['qs1'][-1] = np.inf
    metrics = E.evaluate(truth, posture)
    assert np.isnan(metrics['bias_settle_time_s'])
    assert metrics['nonfinite_count'] == 4
    assert metrics['nonfinite_by_column'] == {'theta3': 3, 'qs1': 1}
    assert np.isnan(metrics['qs_error_rms_deg'])           # not hidden
    assert metrics['joint_rms_deg']['theta3'] == 0.0       # the NaNs lie before the settle


def test_mismatched_time_is_rejected(truth):
    posture = perfect_posture(truth)
    posture['t'] = posture['t'] + 1e-3
    with pytest.raises(ValueError, match='differs from session time'):
        E.evaluate(truth, posture)
    short = {name: values[:-1] for name, values in perfect_posture(truth).items()}
    with pytest.raises(ValueError, match='rows'):
        E.evaluate(truth, short)
    with pytest.raises(ValueError, match='settle'):
        E.evaluate(truth, perfect_posture(truth), settle_s=10.0)


def test_cli_table_json_and_plots(tmp_path, truth):
    session_path, posture_path = tmp_path / 's.csv', tmp_path / 'p.csv'
    session.write_session(session_path, truth, truth.comments)
    posture = perfect_posture(truth)
    posture['theta4'] = posture['theta4'] + np.deg2rad(0.25)
    posture['flags'][3] = 0b101
    session.write_posture(posture_path, posture)
    env = dict(os.environ, PYTHONPATH=os.path.abspath(SCRIPTS))
    result = subprocess.run(
        [sys.executable, '-m', 'armpose.evaluate', '--session', str(session_path),
         '--posture', str(posture_path), '--settle', '1.0', '--plots', str(tmp_path / 'plots'),
         '--json', str(tmp_path / 'm.json')], check=True, env=env, capture_output=True,
        text=True)
    assert 'theta4' in result.stdout and '0.2500' in result.stdout
    metrics = json.loads((tmp_path / 'm.json').read_text())
    assert metrics['joint_rms_deg']['theta4'] == pytest.approx(0.25, abs=1e-6)
    assert metrics['flag_counts'] == {'0': 1, '2': 1}
    assert metrics['settle_s'] == 1.0
    for name in ('joints.png', 'joint_errors.png', 'bias.png', 'quaternions.png'):
        image = (tmp_path / 'plots' / name).read_bytes()
        assert image[:8] == b'\x89PNG\r\n\x1a\n' and len(image) > 10000, name


# --- zxz branches, model mismatch, calibration --------------------------------------------

REFERENCE_COMMIT = 'c55fd8dd934fa699a3531906118ad2a220bcb296'


def run_evaluate(pythonpath, *arguments):
    return subprocess.run([sys.executable, '-m', 'armpose.evaluate', *map(str, arguments)],
                          check=True, env=dict(os.environ, PYTHONPATH=str(pythonpath)),
                          capture_output=True, text=True).stdout


def test_the_report_is_the_reference_commits_for_todays_inputs(tmp_path, truth):
    """Inputs without the new information (no slip, no bit 11, no calibration, truth far
    from the zxz singularities) give the reference commit's report, character for character."""
    old = reference_scripts(tmp_path, REFERENCE_COMMIT,
                            ('evaluate', 'kinematics', 'quat', 'session'))
    session_path, posture_path = tmp_path / 's.csv', tmp_path / 'p.csv'
    session.write_session(session_path, truth, truth.comments)
    posture = perfect_posture(truth)
    posture['theta3'] = posture['theta3'] + np.deg2rad(0.1)
    posture['flags'][100:200] |= 1 << 4
    session.write_posture(posture_path, posture)
    arguments = ('--session', session_path, '--posture', posture_path)
    assert (run_evaluate(os.path.abspath(SCRIPTS), *arguments)
            == run_evaluate(old, *arguments))


def test_joints_are_scored_on_the_truths_branch(truth):
    """(t1 + pi, -t2, t3 + pi) is the rotation (t1, t2, t3): an estimate on the other branch
    (here from t = 3 s, as a filter settling on it would) scores like one on the truth's."""
    posture = perfect_posture(truth)
    later = posture['t'] >= 3.0
    for first, middle, third in ((1, 2, 3), (5, 6, 7)):
        posture[f'theta{first}'][later] += np.pi
        posture[f'theta{middle}'][later] *= -1
        posture[f'theta{third}'][later] += 3 * np.pi        # any turn of 2 pi as well
    posture['theta3'] = posture['theta3'] + np.deg2rad(0.2)
    metrics = E.evaluate(truth, posture)
    for joint in E.JOINTS:
        expected = 0.2 if joint == 'theta3' else 0.0
        assert metrics['joint_rms_deg'][joint] == pytest.approx(expected, abs=1e-9), joint
    # Scored joint by joint without the branch, theta1 would be 180 deg off.
    raw = E.wrap_angle(posture['theta1'] - truth['true_theta1'])[later]
    assert np.min(np.abs(np.rad2deg(raw))) > 179.0
    assert 'gimbal_zone_deg' not in metrics and 'model_mismatch' not in metrics


@pytest.fixture(scope='module')
def hanging():
    """The arm hangs (theta2 = 3 deg) until 3 s, rises, then reaches as in `slow`."""
    return S.simulate('slow', 6.0, 2, rest_start_s=3.0)


def test_near_theta2_zero_the_defined_sum_is_scored(hanging):
    posture = perfect_posture(hanging)
    t = posture['t']
    zone = np.abs(np.sin(hanging['true_theta2'])) < np.sin(np.deg2rad(E.GIMBAL_ZONE_DEG))
    assert np.all(zone[t <= 3.0]) and not np.all(zone)
    # Where only theta1 + theta3 is well defined, move 0.7 deg from theta1 to theta3 (what a
    # held theta1 does) and add 0.05 deg to their sum; outside, theta1 alone is 0.02 deg off.
    posture['theta1'] = posture['theta1'] + np.where(zone, np.deg2rad(0.7), np.deg2rad(0.02))
    posture['theta3'] = posture['theta3'] + np.where(zone, np.deg2rad(-0.65), 0.0)
    metrics = E.evaluate(hanging, posture)
    settled = t >= 2.0
    assert metrics['shoulder_gimbal_samples'] == int(np.sum(zone & settled))
    assert metrics['shoulder_gimbal_combined_rms_deg'] == pytest.approx(0.05, abs=1e-9)
    assert metrics['joint_rms_deg_outside_gimbal']['theta1'] == pytest.approx(0.02, abs=1e-9)
    assert metrics['joint_rms_deg_outside_gimbal']['theta3'] == pytest.approx(0.0, abs=1e-9)
    assert 'wrist_gimbal_samples' not in metrics
    line = [x for x in E.format_report(metrics).splitlines() if x.startswith('theta2 within')]
    assert line == [f"theta2 within 5 deg of 0 or pi: {metrics['shoulder_gimbal_samples']} "
                    'samples, theta1 +- theta3 rms 0.0500 deg there; theta1 / theta3 rms '
                    'elsewhere 0.0200 / 0.0000 deg']


@pytest.fixture(scope='module')
def slipped():
    return S.simulate('fast', 4.0, 2, slip_time=2.5, slip_rotation=(0.0, 0.0, 8.0),
                      **S.patient(3))


def test_model_mismatch_timing_against_the_slip(slipped):
    posture = perfect_posture(slipped)
    flag = 1 << E.MODEL_MISMATCH_BIT
    posture['flags'][1000:1010] |= flag           # false alarms at 1.000 and 1.500 s
    posture['flags'][1500:1505] |= flag
    posture['flags'][2560:] |= flag               # 60 ms after the slip's start
    metrics = E.evaluate(slipped, posture)
    timing = metrics['model_mismatch']
    assert timing['slip_t_s'] == 2.5 and timing['slip_end_s'] == pytest.approx(2.7)
    assert timing['first_raised_s'] == 1.0
    assert timing['first_raised_after_slip_s'] == 2.56
    assert timing['delay_s'] == pytest.approx(0.06, abs=1e-12)
    assert timing['false_alarm_samples'] == 15 and timing['false_alarm_episodes'] == 2
    assert timing['raised_samples'] == 15 + 1441 and timing['raised_episodes'] == 3
    assert E.format_report(metrics).splitlines()[-1] == (
        'model mismatch (bit 11): raised in 1456 samples, 3 episodes; slip 2.500-2.700 s: '
        "first at 2.560 s, +0.060 s after the slip's start; false alarms before it 15 "
        'samples, 2 episodes')
    silent = E.evaluate(slipped, perfect_posture(slipped))['model_mismatch']
    assert np.isnan(silent['first_raised_after_slip_s']) and silent['raised_samples'] == 0
    assert 'never raised after it' in E.format_mismatch(silent)


def test_model_mismatch_without_a_slip_is_all_false_alarms(truth):
    posture = perfect_posture(truth)
    posture['flags'][700:720] |= 1 << E.MODEL_MISMATCH_BIT
    timing = E.evaluate(truth, posture)['model_mismatch']
    assert timing == {'raised_samples': 20, 'raised_episodes': 1, 'first_raised_s': 0.7,
                      'false_alarm_samples': 20, 'false_alarm_episodes': 1}
    assert E.format_mismatch(timing) == ('model mismatch (bit 11): raised in 20 samples, '
                                         '1 episodes, first at 0.700 s; no slip in the '
                                         'session: all false alarms')


def test_calibration_errors_in_mm_and_degrees(tmp_path, slipped):
    session_path = tmp_path / 's.csv'
    session.write_session(session_path, slipped, slipped.comments)
    read = session.read_session(session_path)
    truth = S.truth_parameters(read.comments)
    patient = S.patient(3)
    calibration = {
        'upper_arm_m': patient['upper_arm'] + 0.002, 'forearm_m': patient['forearm'] - 0.0005,
        'shoulder_m': list(np.array(patient['shoulder']) + [0.001, -0.002, 0.002]),
        'mount': list(Q.multiply(patient['mount'], Q.exp_rotation([0.0, 0.0, np.deg2rad(0.5)]))
                      * -1.0),                     # the other sign of the same rotation
        'accel_a_m': list(np.array(patient['accel_a_pos']) + [0.0, 0.004, 0.0]),
        'accel_b_m': list(patient['accel_b_pos']),
        # The file's bias, as the evaluation reads it (9 digits).
        'gyro_bias_radps': list(vectors_of(read, 'true_bias_')[0] + [0.0, 3e-4, -4e-4]),
        'quality': 'good', 'samples_used': 5000,
    }
    errors = E.calibration_errors(calibration, E.session_truth(read))
    assert errors['upper_arm_mm'] == pytest.approx(2.0, abs=1e-9)
    assert errors['forearm_mm'] == pytest.approx(-0.5, abs=1e-9)
    assert errors['shoulder_mm'] == pytest.approx(3.0, abs=1e-9)
    np.testing.assert_allclose(errors['shoulder_components_mm'], [1.0, -2.0, 2.0], atol=1e-9)
    assert errors['mount_deg'] == pytest.approx(0.5, abs=1e-6)
    assert errors['mount_deg_after_slip'] == pytest.approx(
        np.rad2deg(Q.angle_between(calibration['mount'], truth['slip']['mount_after'])))
    assert errors['mount_deg_after_slip'] > 7.0
    assert errors['accel_a_mm'] == pytest.approx(4.0, abs=1e-9)
    assert errors['accel_b_mm'] == 0.0 and errors['accel_b_mm_after_slip'] > 1.0
    assert errors['gyro_bias_rad_s'] == pytest.approx(5e-4, abs=1e-12)

    calibration_path = tmp_path / 'cal.json'
    calibration_path.write_text(json.dumps(calibration))
    alone = run_evaluate(os.path.abspath(SCRIPTS), '--session', session_path, '--calibration',
                         calibration_path, '--json', tmp_path / 'm.json')
    lines = alone.splitlines()
    assert lines[0] == 'calibration error'
    assert lines[1] == '  upper_arm_m         +2.000 mm'
    assert lines[3] == '  shoulder_m           3.000 mm (+1.000, -2.000, +2.000)'
    assert lines[6].startswith('  mount               0.5000 deg; after the slip ')
    written = json.loads((tmp_path / 'm.json').read_text())
    assert written['calibration']['accel_a_mm'] == pytest.approx(4.0, abs=1e-9)
    # With a posture the report is the usual one, then the new lines.
    posture_path = tmp_path / 'p.csv'
    session.write_posture(posture_path, perfect_posture(slipped))
    both = run_evaluate(os.path.abspath(SCRIPTS), '--session', session_path, '--posture',
                        posture_path, '--calibration', calibration_path).splitlines()
    assert both[0].startswith('samples 4001, evaluated after 2 s: 2001')
    assert len(lines) == 8
    assert both[-10].startswith('model mismatch (bit 11): raised in 0 samples')
    assert both[-9] == '' and both[-8:] == lines


def vectors_of(columns, prefix):
    return np.stack([columns[prefix + a] for a in 'xyz'], axis=-1)


def test_bad_calibration_files_are_refused(tmp_path, truth):
    session_path = tmp_path / 's.csv'
    session.write_session(session_path, truth, truth.comments)
    env = dict(os.environ, PYTHONPATH=os.path.abspath(SCRIPTS))
    for content, message in [('{"mount": [1, 0, 0]}', 'mount: expected 4 numbers, got 3'),
                             ('{"shoulder_m": "left"}', 'shoulder_m: expected 3 numbers'),
                             ('[1, 2]', 'expected a JSON object'), ('{', 'not JSON')]:
        path = tmp_path / 'cal.json'
        path.write_text(content)
        result = subprocess.run([sys.executable, '-m', 'armpose.evaluate', '--session',
                                 str(session_path), '--calibration', str(path)], env=env,
                                capture_output=True, text=True)
        assert result.returncode == 2 and message in result.stderr, (content, result.stderr)
