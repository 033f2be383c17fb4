"""Sessions that start as real ones do: 2-3 s at rest with the arm hanging (theta2 = 3 deg,
where the swivel is weakly observable and the gyro bias unknown), then the rise and the
scenario. Through the C replay binary, scored on rotations (Q_s) and on the joints where they
are defined (armpose.evaluate leaves theta1, theta3 out near theta2 = 0)."""
import subprocess

import numpy as np
import pytest

from armpose import evaluate, kinematics, quat, session, simulate

DURATION_S = 8.0
BIAS_SETTLED_RAD_S = 2e-3
JOINT_BAR_DEG = {'slow': 0.15, 'fast': 0.15, 'wall': 0.12}


def patient_options(patient):
    joined = lambda values: ','.join(repr(float(v)) for v in values)
    return ['--upper-arm', repr(patient['upper_arm']), '--forearm', repr(patient['forearm']),
            '--shoulder', joined(patient['shoulder']), '--mount', joined(patient['mount']),
            '--accel-a-pos', joined(patient['accel_a_pos']),
            '--accel-b-pos', joined(patient['accel_b_pos'])]


def replay(armpose_sim, tmp_path, scenario, seed, rest_s, patient=None):
    session_path, posture_path = tmp_path / 'session.csv', tmp_path / 'posture.csv'
    columns = simulate.simulate(scenario, DURATION_S, seed, rest_start_s=rest_s,
                                **(patient or {}))
    session.write_session(session_path, columns, columns.comments)
    options = patient_options(patient) if patient else []
    subprocess.run([str(armpose_sim), '--input', str(session_path), '--output',
                    str(posture_path), '--quiet', *options], check=True)
    return columns, session.read_posture(posture_path)


def errors(columns, posture):
    """t, the max-axis bias error and the Q_s error (deg) per sample, the first movement."""
    t = np.asarray(columns['t'])
    bias = np.stack([posture[f'bias_{a}'] - columns[f'true_bias_{a}'] for a in 'xyz'], -1)
    qs = np.stack([posture[f'qs{i}'] for i in range(4)], -1)
    qs = qs / np.linalg.norm(qs, axis=-1)[:, None]
    true_qs = np.stack([columns[f'true_qs{i}'] for i in range(4)], -1)
    qs_error = np.rad2deg(quat.angle_between(qs, true_qs))
    rate = np.linalg.norm(np.stack([columns[f'true_gyro_{a}'] for a in 'xyz'], -1), axis=-1)
    moved = float(t[np.argmax(rate > 1e-3)])
    return t, np.max(np.abs(bias), axis=-1), qs_error, moved


CASES = [('slow', 1, 2.0), ('fast', 2, 2.5), ('wall', 3, 3.0), ('slow', 4, 3.0),
         ('fast', 5, 2.0), ('wall', 6, 2.5)]


@pytest.mark.parametrize('patient_seed', [None, 7])
@pytest.mark.parametrize('scenario, seed, rest_s', CASES)
def test_a_rest_start_settles_before_the_arm_has_moved(armpose_sim, tmp_path, scenario, seed,
                                                       rest_s, patient_seed):
    """The bias within 2e-3 rad/s on every axis from 0.5 s after the first movement on
    (measured: at most 1.33e-3 over 72 sessions of 2-3 s rests, slow, fast and wall, seeds
    1-6, with and without a patient's mounting), and no transient once the arm moves: the
    Q_s error in the 1.5 s after the first movement (the rise out of the hanging posture, at
    up to 1 rad/s) held to 0.065 deg RMS (0.08 with a patient's mounting), its maximum to
    the whole session's bars, 0.15 deg (test_end_to_end) and 0.25 deg with a patient's
    mounting (whose lever-arm compensation lags in brisk moves: the later moves of those
    sessions reach 0.095 and 0.206 deg)."""
    patient = simulate.patient(patient_seed) if patient_seed is not None else None
    columns, posture = replay(armpose_sim, tmp_path, scenario, seed, rest_s, patient)
    t, bias_error, qs_error, moved = errors(columns, posture)
    assert abs(moved - rest_s) < 0.05
    assert np.all(np.isfinite(qs_error))
    after = t >= moved + 0.5
    assert np.max(bias_error[after]) < BIAS_SETTLED_RAD_S, np.max(bias_error[after])
    rise = (t >= moved) & (t < moved + 1.5)
    rise_rms = float(np.sqrt(np.mean(qs_error[rise] ** 2)))
    assert rise_rms <= (0.065 if patient is None else 0.08), rise_rms
    assert np.max(qs_error[t >= moved]) <= (0.15 if patient is None else 0.25)
    m = evaluate.evaluate(columns, posture, settle_s=2.0)
    assert max(m['joint_rms_deg'].values()) <= JOINT_BAR_DEG[scenario], m['joint_rms_deg']


def test_a_hanging_arm_is_scored_on_its_defined_angles():
    """At theta2 = 0 only theta1 + theta3 is defined: an estimate that splits it otherwise is
    the same rotation and must not score as a joint error (it did, 5-9 deg RMS, when the
    joints were scored in the zone); the sum and Q_s are still scored there."""
    columns = simulate.simulate('slow', 5.0, 2, rest_start_s=3.0, rest_elevation_deg=0.0)
    t = np.asarray(columns['t'])
    posture = {'t': t, 'flags': np.zeros(len(t), dtype=np.int64)}
    for i in range(1, 8):
        posture[f'theta{i}'] = np.array(columns[f'true_theta{i}'], dtype=float)
    for i in range(4):
        posture[f'qs{i}'] = np.array(columns[f'true_qs{i}'], dtype=float)
    _, qe, qw, _, _, _ = kinematics.forward(
        np.stack([columns[f'true_theta{i}'] for i in range(1, 8)], -1), 1.0, 1.0)
    for i in range(4):
        posture[f'qe{i}'], posture[f'qw{i}'] = qe[:, i], qw[:, i]
    for a in 'xyz':
        posture[f'bias_{a}'] = np.array(columns[f'true_bias_{a}'], dtype=float)
    hanging = t < 3.0
    split = np.deg2rad(40.0)
    posture['theta1'] = posture['theta1'] + np.where(hanging, split, 0.0)
    posture['theta3'] = posture['theta3'] - np.where(hanging, split, 0.0)
    m = evaluate.evaluate(columns, posture, settle_s=2.0)
    assert m['joint_rms_deg']['theta1'] == pytest.approx(0.0, abs=1e-9)
    assert m['joint_rms_deg']['theta3'] == pytest.approx(0.0, abs=1e-9)
    assert m['shoulder_gimbal_combined_rms_deg'] == pytest.approx(0.0, abs=1e-9)
    assert m['qs_error_rms_deg'] == pytest.approx(0.0, abs=1e-6)
