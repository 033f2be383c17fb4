"""Calibration from a minute of ordinary reaching (armpose-sim --calibrate), held to the
real-patient targets on simulated patients, then the calibration applied to other
sessions of the same patient (armpose-sim --calibration)."""
import json
import subprocess

import numpy as np
import pytest

from armpose import evaluate, quat, session, simulate

# Patients drawn across real patients' ranges (simulate.patient): upper arms 0.23-0.37 m,
# the shoulder 1-7 cm from the robot's origin, the board turned 1-10 deg, points 2-6 cm
# off the axis. Seed 3 is the short-armed one that falls into a wrong minimum from the
# nominal lengths alone.
PATIENTS = [1, 2, 3, 4]
CALIBRATION_SEED_OFFSET = 100
# The targets, from 60 s of slow reaching.
SHOULDER_MM, SEGMENT_MM, MOUNT_DEG = 0.5, 0.3, 0.1
POINT_AXIAL_MM, POINT_RADIAL_MM, BIAS_RADPS = 3.0, 2.0, 0.5e-3


def simulate_to(path, scenario, duration, seed, patient):
    columns = simulate.simulate(scenario, duration, seed, **patient)
    session.write_session(path, columns, columns.comments)
    return columns


def calibrate(armpose_sim, tmp_path, patient_seed, duration=60.0):
    patient = simulate.patient(patient_seed)
    session_path = tmp_path / f'cal_{patient_seed}.csv'
    out = tmp_path / f'cal_{patient_seed}.json'
    columns = simulate_to(session_path, 'slow', duration, patient_seed + CALIBRATION_SEED_OFFSET,
                          patient)
    run = subprocess.run([str(armpose_sim), '--calibrate', '--input', str(session_path),
                          '--calibration-out', str(out)], capture_output=True, text=True)
    return patient, columns, run, out


def true_bias(columns):
    return np.array([columns['true_bias_x'][0], columns['true_bias_y'][0],
                     columns['true_bias_z'][0]])


@pytest.fixture(scope='module', params=PATIENTS)
def calibrated(request, armpose_sim, tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp(f'patient{request.param}')
    patient, columns, run, out = calibrate(armpose_sim, tmp_path, request.param)
    assert run.returncode == 0, run.stderr
    return request.param, patient, columns, json.loads(out.read_text()), out, tmp_path


def test_parameters_meet_the_targets(calibrated):
    _, patient, columns, cal, _, _ = calibrated
    assert set(cal) == {'upper_arm_m', 'forearm_m', 'shoulder_m', 'mount', 'accel_a_m',
                        'accel_b_m', 'gyro_bias_radps', 'uncertainty', 'quality', 'samples_used'}
    assert cal['quality'] == {'verdict': 'good', 'reasons': []}
    assert cal['samples_used'] == 60000
    shoulder = 1e3 * np.abs(np.subtract(cal['shoulder_m'], patient['shoulder']))
    assert shoulder.max() <= SHOULDER_MM, shoulder
    assert 1e3 * abs(cal['upper_arm_m'] - patient['upper_arm']) <= SEGMENT_MM
    assert 1e3 * abs(cal['forearm_m'] - patient['forearm']) <= SEGMENT_MM
    mount_error = np.rad2deg(quat.angle_between(np.array(cal['mount']),
                                                np.array(patient['mount'])))
    assert mount_error <= MOUNT_DEG
    for key, truth in (('accel_a_m', 'accel_a_pos'), ('accel_b_m', 'accel_b_pos')):
        error = 1e3 * np.abs(np.subtract(cal[key], patient[truth]))
        assert error[2] <= POINT_AXIAL_MM and error[:2].max() <= POINT_RADIAL_MM, (key, error)
    bias = np.abs(np.subtract(cal['gyro_bias_radps'], true_bias(columns)))
    assert bias.max() <= BIAS_RADPS, bias


def test_uncertainty_is_not_overconfident(calibrated):
    """Each error within four of its stated sigmas (the sigmas are scaled for the smoothing's
    correlation; measured errors are 0.1-2 sigma)."""
    _, patient, columns, cal, _, _ = calibrated
    u = cal['uncertainty']
    assert set(u) == {'upper_arm_m', 'forearm_m', 'shoulder_m', 'mount', 'accel_a_m',
                      'accel_b_m', 'gyro_bias_radps'}
    assert abs(cal['upper_arm_m'] - patient['upper_arm']) <= 4 * u['upper_arm_m']
    assert abs(cal['forearm_m'] - patient['forearm']) <= 4 * u['forearm_m']
    assert np.all(np.abs(np.subtract(cal['shoulder_m'], patient['shoulder']))
                  <= 4 * np.array(u['shoulder_m']))
    assert np.all(np.abs(np.subtract(cal['gyro_bias_radps'], true_bias(columns)))
                  <= 4 * np.array(u['gyro_bias_radps']))


POSTURE_BAR_DEG, QS_BAR_DEG = 0.15, 0.06


@pytest.mark.parametrize('scenario', ['slow', 'fast', 'wall'])
def test_calibrated_tracking_meets_the_bars(armpose_sim, calibrated, scenario):
    """Another session of the same patient, tracked with the calibration file alone (the
    nominal geometry otherwise): every joint within 0.15 deg RMS, Q_s within 0.06 deg."""
    seed, patient, _, _, cal_path, tmp_path = calibrated
    session_path = tmp_path / f'{scenario}.csv'
    posture_path = tmp_path / f'{scenario}_posture.csv'
    columns = simulate_to(session_path, scenario, 20.0, seed + 10, patient)
    subprocess.run([str(armpose_sim), '--input', str(session_path), '--output',
                    str(posture_path), '--calibration', str(cal_path), '--quiet'], check=True)
    m = evaluate.evaluate(columns, session.read_posture(posture_path), settle_s=2.0)
    assert max(m['joint_rms_deg'].values()) <= POSTURE_BAR_DEG, m['joint_rms_deg']
    assert m['qs_error_rms_deg'] <= QS_BAR_DEG


def test_a_short_session_is_poor_and_writes_nothing(armpose_sim, tmp_path):
    _, _, run, out = calibrate(armpose_sim, tmp_path, 1, duration=20.0)
    assert run.returncode == 1
    assert 'calibration poor' in run.stderr
    assert 'too little movement collected' in run.stderr
    assert not out.exists()


def test_an_explicit_option_overrides_the_file(armpose_sim, tmp_path):
    cal = tmp_path / 'cal.json'
    cal.write_text(json.dumps({
        'upper_arm_m': 0.31, 'forearm_m': 0.26, 'shoulder_m': [0.01, 0.02, 0.03],
        'mount': [1, 0, 0, 0], 'accel_a_m': [0, 0, -0.1], 'accel_b_m': [0, 0, -0.22],
        'gyro_bias_radps': [0, 0, 0], 'uncertainty': {}, 'quality': {'verdict': 'good'},
        'samples_used': 1}))
    # An upper arm the file's point B does not fit (B below the elbow) is refused once the
    # option wins, and the message says which value came from where.
    run = subprocess.run([str(armpose_sim), '--calibration', str(cal), '--upper-arm', '0.2',
                          '--input', '/dev/null', '--output', '/dev/null'],
                         capture_output=True, text=True)
    assert run.returncode == 2, run.stderr
    assert f'--accel-b-pos (from {cal}, 0,0,-0.22): accel_b_m must lie between' in run.stderr
    run = subprocess.run([str(armpose_sim), '--calibration', str(cal), '--input', '/dev/null',
                          '--output', '/dev/null'], capture_output=True, text=True)
    # From the file alone the configuration is accepted: what fails is the empty session.
    assert run.returncode == 1 and 'empty file' in run.stderr, run.stderr


BAD_FILES = {
    'missing key': ({'upper_arm_m': 0.3}, "missing key 'forearm_m'"),
    'wrong length': ({'shoulder_m': [0, 0]}, 'shoulder_m: expected 3 numbers'),
    'not a number': ({'forearm_m': 'long'}, 'expected a number'),
    'non-unit mount': ({'mount': [2, 0, 0, 0]}, 'mount'),
    'shoulder 2 m away': ({'shoulder_m': [2, 0, 0]}, 'shoulder_m'),
    'huge number': ({'forearm_m': 1e39}, 'not a finite number as a float'),
}


@pytest.mark.parametrize('case', sorted(BAD_FILES))
def test_a_bad_calibration_file_is_refused(armpose_sim, tmp_path, case):
    values = {'upper_arm_m': 0.3, 'forearm_m': 0.27, 'shoulder_m': [0, 0, 0],
              'mount': [1, 0, 0, 0], 'accel_a_m': [0, 0, -0.1], 'accel_b_m': [0, 0, -0.22],
              'gyro_bias_radps': [0, 0, 0]}
    change, message = BAD_FILES[case]
    values.update(change)
    if case == 'missing key':
        del values['forearm_m']
    cal = tmp_path / 'bad.json'
    cal.write_text(json.dumps(values))
    run = subprocess.run([str(armpose_sim), '--calibration', str(cal), '--input', '/dev/null',
                          '--output', str(tmp_path / 'out.csv')], capture_output=True,
                         text=True)
    assert run.returncode in (1, 2), run.stderr
    assert message in run.stderr and 'bad.json' in run.stderr, run.stderr
    assert not (tmp_path / 'out.csv').exists()


@pytest.mark.parametrize('text, message', [
    ('', "expected '{'"), ('[1]', "expected '{'"), ('{"upper_arm_m": 0.3,}', 'expected \'"\''),
    ('{"upper_arm_m": 0.3, "upper_arm_m": 0.3}', 'given twice'), ('{} x', 'text after'),
    ('{"a": "\x01"}', 'control character'), ('[' * 100, "expected '{'"),
    ('{"a": ' + '[' * 100 + ']' * 100 + '}', 'nested too deeply')])
def test_malformed_json_is_refused(armpose_sim, tmp_path, text, message):
    cal = tmp_path / 'bad.json'
    cal.write_text(text)
    run = subprocess.run([str(armpose_sim), '--calibration', str(cal), '--input', '/dev/null',
                          '--output', '/dev/null'], capture_output=True, text=True)
    assert run.returncode == 1 and message in run.stderr, run.stderr


@pytest.mark.parametrize('args, message', [
    (['--calibrate', '--input', 'x.csv'], '--calibrate needs --input'),
    (['--calibration-out', 'c.json', '--input', 'x.csv', '--output', 'y'],
     '--calibration-out needs --calibrate'),
    (['--calibrate', '--input', 'x', '--calibration-out', 'c', '--output', 'y'],
     'cannot be used with it'),
    (['--calibrate', '--input', 'x', '--calibration-out', 'c', '--adc'], 'cannot be used')])
def test_calibration_options_are_checked(armpose_sim, args, message):
    run = subprocess.run([str(armpose_sim), *args], capture_output=True, text=True)
    assert run.returncode == 2 and message in run.stderr, run.stderr


def run_calibration(armpose_sim, tmp_path, name, patient_seed, *options, **changes):
    patient = dict(simulate.patient(patient_seed), **changes)
    path = tmp_path / f'{name}.csv'
    columns = simulate_to(path, 'slow', 60.0, patient_seed + CALIBRATION_SEED_OFFSET, patient)
    out = tmp_path / f'{name}.json'
    run = subprocess.run([str(armpose_sim), '--calibrate', '--input', str(path),
                          '--calibration-out', str(out), *options],
                         capture_output=True, text=True)
    return columns, run, out


@pytest.mark.parametrize('change', [dict(slip_time=30.0, slip_rotation=(0.0, 0.0, 5.0)),
                                    dict(shoulder_motion_m=0.02)])
def test_a_session_the_model_does_not_fit_is_poor(armpose_sim, tmp_path, change):
    """A band turning 5 deg half-way, or a clavicle lifting the shoulder 2 cm: the angle
    residual (measured 17.5 and 1.8 mrad, against 0.14-0.17 at the noise) says so."""
    _, run, out = run_calibration(armpose_sim, tmp_path, 'misfit', 1, **change)
    assert run.returncode == 1
    assert 'do not fit the arm model' in run.stderr
    assert not out.exists()


def test_far_starting_lengths_still_find_the_patient(armpose_sim, tmp_path):
    """The short-armed patient 3 (0.234 / 0.231 m) from the longest nominal arm the rules
    allow a patient: the reach-scaled start finds it (measured: 0.045 mm, 0.022 mm)."""
    _, run, out = run_calibration(armpose_sim, tmp_path, 'far', 3, '--upper-arm', '0.38',
                                  '--forearm', '0.33')
    assert run.returncode == 0, run.stderr
    cal, patient = json.loads(out.read_text()), simulate.patient(3)
    assert 1e3 * abs(cal['upper_arm_m'] - patient['upper_arm']) <= SEGMENT_MM
    assert 1e3 * abs(cal['forearm_m'] - patient['forearm']) <= SEGMENT_MM


def test_brisk_reaching_calibrates_too(armpose_sim, tmp_path):
    """A minute of fast reaching instead of slow: windows of large angular acceleration count
    less and weigh the points towards eq 5's lever. Measured on patients 1 and 2: shoulder
    0.05-0.11 mm, lengths 0.07-0.15 mm, mounting 0.02-0.05 deg."""
    patient = simulate.patient(1)
    path = tmp_path / 'fast.csv'
    columns = simulate_to(path, 'fast', 60.0, 201, patient)
    out = tmp_path / 'fast.json'
    run = subprocess.run([str(armpose_sim), '--calibrate', '--input', str(path),
                          '--calibration-out', str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    errors = evaluate.calibration_errors(json.loads(out.read_text()),
                                         evaluate.session_truth(columns))
    assert errors['shoulder_mm'] <= SHOULDER_MM
    assert abs(errors['upper_arm_mm']) <= SEGMENT_MM and abs(errors['forearm_mm']) <= SEGMENT_MM
    assert errors['mount_deg'] <= MOUNT_DEG
