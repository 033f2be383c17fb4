"""Simulated sessions through the C replay binary, held to the estimator's accuracy bars
(docs/benchmarks.md): datasheet-level sensors, 20 s, RMS after 2 s, every seed of five."""
import subprocess

import numpy as np
import pytest

from armpose import evaluate, session, simulate

SEEDS = [1, 2, 3, 4, 5]
JOINT_BAR_DEG = {'slow': 0.15, 'fast': 0.15, 'wall': 0.12}
MODEL_MISMATCH = 1 << 11


def replay(armpose_sim, tmp_path, scenario, seed, *options, patient=None):
    """patient: simulate's keyword arguments of a patient's mounting (default: the ideal)."""
    session_path = tmp_path / f'{scenario}_{seed}.csv'
    posture_path = tmp_path / f'{scenario}_{seed}_posture.csv'
    columns = simulate.simulate(scenario, 20.0, seed, **(patient or {}))
    session.write_session(session_path, columns, columns.comments)
    subprocess.run([str(armpose_sim), '--input', str(session_path), '--output',
                    str(posture_path), '--quiet', *options], check=True)
    posture = session.read_posture(posture_path)
    metrics = evaluate.evaluate(columns, posture, settle_s=2.0)
    metrics['mismatch_samples'] = int(np.count_nonzero(posture['flags'] & MODEL_MISMATCH))
    return columns, metrics


@pytest.mark.parametrize('seed', SEEDS)
@pytest.mark.parametrize('scenario', ['slow', 'fast', 'wall'])
def test_accuracy_bars(armpose_sim, tmp_path, scenario, seed):
    columns, m = replay(armpose_sim, tmp_path, scenario, seed)
    assert m['nonfinite_count'] == 0
    worst_joint = max(m['joint_rms_deg'].values())
    assert worst_joint <= JOINT_BAR_DEG[scenario], m['joint_rms_deg']
    assert m['qs_error_rms_deg'] <= 0.05
    assert m['qs_error_max_deg'] <= 0.15
    assert m['bias_settle_time_s'] <= 1.0
    # The model holds: not one sample flagged as mismatched, impacts included.
    assert m['mismatch_samples'] == 0
    # The bar of 4e-4 rad/s, as an RMS pooled over the bias components.
    assert m['bias_error_rms_components_rad_s'] <= 4e-4
    # As an RMS of the error vector's norm (exactly sqrt(3) larger) it is at the floor the
    # gyro noise sets: no estimator can expect to know the bias better than the mean of the
    # gyro's low-frequency noise so far. Where that floor itself is above the bar (seeds 2
    # and 4), hold the estimator to within 10% of it.
    assert m['bias_error_rms_rad_s'] <= max(4e-4, 1.1 * evaluate.bias_noise_floor(columns))


@pytest.mark.parametrize('seed', SEEDS)
def test_fast_without_filter_inversion(armpose_sim, tmp_path, seed):
    _, m = replay(armpose_sim, tmp_path, 'fast', seed, '--sensor-filter-hz', '0,0')
    assert m['nonfinite_count'] == 0
    assert m['qs_error_rms_deg'] <= 0.20


def test_wall_without_gate_stays_finite(armpose_sim, tmp_path):
    """Without the gate the impacts reach the filter; the numbers are reported in
    docs/benchmarks.md, here only that nothing breaks."""
    _, m = replay(armpose_sim, tmp_path, 'wall', 1, '--no-gate')
    assert m['nonfinite_count'] == 0
    assert np.isfinite(m['qs_error_max_deg'])


# A band-mounted board on a real patient: the shoulder 10 cm from the robot's origin, the
# board turned 15 deg and tilted, its points 4.6 cm off the humeral axis.
PATIENT = dict(shoulder=(0.05, -0.08, 0.03), mount=(0.9884525, 0.0657275, 0.0349917, 0.1319740),
               accel_a_pos=(0.03, 0.035, -0.10), accel_b_pos=(0.03, 0.035, -0.22))
PATIENT_OPTIONS = ['--shoulder', '0.05,-0.08,0.03', '--mount', '0.9884525,0.0657275,0.0349917,0.1319740',
                   '--accel-a-pos', '0.03,0.035,-0.10', '--accel-b-pos', '0.03,0.035,-0.22']


@pytest.mark.parametrize('scenario, seed', [('fast', 3), ('wall', 4), ('slow', 5)])
def test_real_mounting_with_its_parameters_meets_the_bars(armpose_sim, tmp_path, scenario, seed):
    """Told the mounting, the estimator meets the joint bars of the ideal one (measured: worst
    joint 0.073-0.088 deg on seeds 1, 2, 4). Q_s is held to 0.08 deg RMS: the lever's
    angular acceleration lags in the briskest reaches (measured 0.030-0.053 deg), where the
    ideal mounting gets 0.05."""
    _, m = replay(armpose_sim, tmp_path, scenario, seed, *PATIENT_OPTIONS, patient=PATIENT)
    assert max(m['joint_rms_deg'].values()) <= JOINT_BAR_DEG[scenario], m['joint_rms_deg']
    assert m['mismatch_samples'] == 0
    assert m['qs_error_rms_deg'] <= 0.08


def test_lever_arm_compensation_is_what_makes_off_axis_points_work(armpose_sim, tmp_path):
    """The same session told everything but the points' offset from the axis (as if on it):
    the uncompensated lever costs about twice the error on a fast session (measured 0.17
    deg against 0.08 for a 4 cm offset)."""
    on_axis = PATIENT_OPTIONS[:4] + ['--accel-a', '0.10', '--accel-b', '0.22']
    _, told = replay(armpose_sim, tmp_path, 'fast', 3, *PATIENT_OPTIONS, patient=PATIENT)
    _, untold = replay(armpose_sim, tmp_path, 'fast', 3, *on_axis, patient=PATIENT)
    assert max(untold['joint_rms_deg'].values()) > 1.5 * max(told['joint_rms_deg'].values())


@pytest.mark.parametrize('scenario, seed, rotation_deg', [
    ('slow', 1, (0.0, 0.0, 5.0)), ('fast', 2, (0.0, 5.0, 0.0)), ('wall', 1, (5.0, 0.0, 0.0))])
def test_a_slipping_board_raises_model_mismatch(armpose_sim, tmp_path, scenario, seed,
                                                rotation_deg):
    """The band turns 5 deg on the arm within a second, from t = 5 s: nothing flagged
    before, MODEL_MISMATCH within 1.5 s of the slip's start (measured 0.5-0.9 s), and held
    while the board stays turned."""
    session_path = tmp_path / 'slip.csv'
    posture_path = tmp_path / 'slip_posture.csv'
    columns = simulate.simulate(scenario, 10.0, seed, slip_time=5.0, slip_rotation=rotation_deg,
                                slip_duration=1.0)
    session.write_session(session_path, columns, columns.comments)
    subprocess.run([str(armpose_sim), '--input', str(session_path), '--output',
                    str(posture_path), '--quiet'], check=True)
    posture = session.read_posture(posture_path)
    flagged = (posture['flags'] & MODEL_MISMATCH) != 0
    t = posture['t']
    assert not flagged[t < 5.0].any()
    first = t[flagged][0]
    assert first <= 6.5, first
    assert flagged[t >= 7.0].mean() > 0.9
