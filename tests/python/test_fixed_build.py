"""The fixed-point build (ARITH=fixed, build/host-fixed-san/armpose-sim) against the float
build on the same simulated sessions: the float build's accuracy bars, every joint close to
the float build's (within 0.05 deg RMS; FIXED_TO_FLOAT_BAR_DEG below), and no
fixed-point result ever clamped.

The fixed build's sanitized binary is compiled with FX_COUNT_SATURATIONS: every clamp by
fx_saturate and fx_shift64 (the layer's saturating arithmetic) is counted and printed on
stderr at exit, and the tests hold the count to zero. UBSan (-fno-sanitize-recover) stops
the program at a signed overflow or bad shift on the paths the optimised build executes."""
import os
import pathlib
import re
import subprocess

import pytest

from armpose import evaluate, session, simulate

ROOT = pathlib.Path(__file__).resolve().parents[2]
SEEDS = [1, 2, 3, 4, 5]
JOINT_BAR_DEG = {'slow': 0.15, 'fast': 0.15, 'wall': 0.12}
# The bar is 0.05 deg RMS per joint between the builds. Measured (worst joint, seeds
# 1-5): 0.00054-0.00068 deg with the defaults, 0.0013 without the filter inversion, 0.00024
# over 10 minutes; with the points off the axis (OFF_AXIS below, fast and wall, seeds 1, 2,
# 4) 0.00046-0.00106, 0.00071-0.00090 without the gate. Held to 3x the worst of those, so
# that a regression shows long before the bar.
FIXED_TO_FLOAT_BAR_DEG = 0.004
SATURATIONS_RE = re.compile(r'^fixed-point saturations: (\d+)$', re.M)
# Points 4.6 cm off the humeral axis, as test_end_to_end's patient: both builds compensate
# their lever.
OFF_AXIS = dict(accel_a_pos=(0.03, 0.035, -0.10), accel_b_pos=(0.03, 0.035, -0.22))
OFF_AXIS_OPTIONS = ['--accel-a-pos', '0.03,0.035,-0.10', '--accel-b-pos', '0.03,0.035,-0.22']


@pytest.fixture(scope='session')
def fixed_sim():
    path = pathlib.Path(os.environ.get('ARMPOSE_SIM_FIXED',
                                       ROOT / 'build/host-fixed-san/armpose-sim'))
    if not path.exists():
        subprocess.run(['make', '-C', str(ROOT), 'ARITH=fixed', str(path.relative_to(ROOT))],
                       check=True)
    return path


def run(sim, session_path, posture_path, *options):
    result = subprocess.run([str(sim), '--input', str(session_path), '--output',
                             str(posture_path), '--quiet', *options],
                            capture_output=True, text=True, check=True)
    return result.stderr


def saturations(stderr):
    match = SATURATIONS_RE.search(stderr)
    assert match, f'no saturation count in the fixed build\'s stderr:\n{stderr}'
    return int(match.group(1))


def replay_both(armpose_sim, fixed_sim, tmp_path, scenario, seed, duration_s=20.0, *options,
                patient=None):
    session_path = tmp_path / f'{scenario}_{seed}.csv'
    columns = simulate.simulate(scenario, duration_s, seed, **(patient or {}))
    session.write_session(session_path, columns, columns.comments)
    float_path = tmp_path / f'{scenario}_{seed}_float.csv'
    fixed_path = tmp_path / f'{scenario}_{seed}_fixed.csv'
    run(armpose_sim, session_path, float_path, *options)
    stderr = run(fixed_sim, session_path, fixed_path, *options)
    float_posture = session.read_posture(float_path)
    fixed_posture = session.read_posture(fixed_path)
    return columns, float_posture, fixed_posture, stderr


@pytest.mark.parametrize('seed', SEEDS)
@pytest.mark.parametrize('scenario', ['slow', 'fast', 'wall'])
def test_fixed_meets_the_bars_and_follows_float(armpose_sim, fixed_sim, tmp_path, scenario,
                                                seed):
    columns, float_posture, fixed_posture, stderr = replay_both(
        armpose_sim, fixed_sim, tmp_path, scenario, seed)
    assert saturations(stderr) == 0
    difference = evaluate.joint_difference_rms_deg(fixed_posture, float_posture)
    assert max(difference.values()) <= FIXED_TO_FLOAT_BAR_DEG, difference
    m = evaluate.evaluate(columns, fixed_posture, settle_s=2.0)
    assert max(m['joint_rms_deg'].values()) <= JOINT_BAR_DEG[scenario], m['joint_rms_deg']
    assert m['qs_error_rms_deg'] <= 0.05
    assert m['qs_error_max_deg'] <= 0.15
    assert m['bias_settle_time_s'] <= 1.0
    assert m['bias_error_rms_rad_s'] <= max(4e-4, 1.1 * evaluate.bias_noise_floor(columns))


def test_fixed_fast_without_filter_inversion(armpose_sim, fixed_sim, tmp_path):
    columns, float_posture, fixed_posture, stderr = replay_both(
        armpose_sim, fixed_sim, tmp_path, 'fast', 1, 20.0, '--sensor-filter-hz', '0,0')
    assert saturations(stderr) == 0
    m = evaluate.evaluate(columns, fixed_posture, settle_s=2.0)
    assert m['qs_error_rms_deg'] <= 0.20
    difference = evaluate.joint_difference_rms_deg(fixed_posture, float_posture)
    assert max(difference.values()) <= FIXED_TO_FLOAT_BAR_DEG, difference


def test_fixed_wall_without_gate(armpose_sim, fixed_sim, tmp_path):
    """Without the gate the impacts reach the filter: the largest inputs the estimator sees."""
    columns, float_posture, fixed_posture, stderr = replay_both(
        armpose_sim, fixed_sim, tmp_path, 'wall', 1, 20.0, '--no-gate')
    assert saturations(stderr) == 0
    difference = evaluate.joint_difference_rms_deg(fixed_posture, float_posture)
    assert max(difference.values()) <= FIXED_TO_FLOAT_BAR_DEG, difference


@pytest.mark.parametrize('seed', [1, 2, 4])
@pytest.mark.parametrize('scenario', ['fast', 'wall'])
def test_fixed_off_axis_points_follow_float(armpose_sim, fixed_sim, tmp_path, scenario, seed):
    """Points off the axis: the fixed build's lever-arm compensation (fixed/fixed_lever.h)
    follows the float build's as closely as on the axis, without a clamp. Measured worst
    joint 0.072-0.087 deg in both builds; Q_s held to 0.08 deg RMS as in test_end_to_end."""
    columns, float_posture, fixed_posture, stderr = replay_both(
        armpose_sim, fixed_sim, tmp_path, scenario, seed, 20.0, *OFF_AXIS_OPTIONS,
        patient=OFF_AXIS)
    assert saturations(stderr) == 0
    difference = evaluate.joint_difference_rms_deg(fixed_posture, float_posture)
    assert max(difference.values()) <= FIXED_TO_FLOAT_BAR_DEG, difference
    m = evaluate.evaluate(columns, fixed_posture, settle_s=2.0)
    assert max(m['joint_rms_deg'].values()) <= JOINT_BAR_DEG[scenario], m['joint_rms_deg']
    assert m['qs_error_rms_deg'] <= 0.08


def test_fixed_off_axis_wall_without_gate(armpose_sim, fixed_sim, tmp_path):
    """The impacts through the lever: the largest angular accelerations the observer sees."""
    columns, float_posture, fixed_posture, stderr = replay_both(
        armpose_sim, fixed_sim, tmp_path, 'wall', 1, 20.0, '--no-gate', *OFF_AXIS_OPTIONS,
        patient=OFF_AXIS)
    assert saturations(stderr) == 0
    difference = evaluate.joint_difference_rms_deg(fixed_posture, float_posture)
    assert max(difference.values()) <= FIXED_TO_FLOAT_BAR_DEG, difference


def test_fixed_ten_minute_session(armpose_sim, fixed_sim, tmp_path):
    """600,000 steps of continuous reaching: no clamp, and no drift away from the float
    build (the covariance recursion and the unwrapped angles run the whole time)."""
    columns, float_posture, fixed_posture, stderr = replay_both(
        armpose_sim, fixed_sim, tmp_path, 'fast', 6, 600.0)
    assert len(fixed_posture['t']) == 600001
    assert saturations(stderr) == 0
    difference = evaluate.joint_difference_rms_deg(fixed_posture, float_posture)
    assert max(difference.values()) <= FIXED_TO_FLOAT_BAR_DEG, difference
    m = evaluate.evaluate(columns, fixed_posture, settle_s=2.0)
    assert max(m['joint_rms_deg'].values()) <= JOINT_BAR_DEG['fast'], m['joint_rms_deg']
    assert m['qs_error_rms_deg'] <= 0.05


@pytest.mark.parametrize('options, message', [
    (['--accel-a', '0.2', '--accel-b', '0.205'], '1/16 of the farther'),
    (['--accel-a', '0.1', '--accel-b', '0.105'], 'accel_b_m must be at least 1/16'),
])
def test_fixed_refuses_what_its_formats_cannot_hold(fixed_sim, tmp_path, options, message):
    """A configuration the float build takes but the Q formats cannot: a clear error, no
    output file."""
    columns = simulate.simulate('slow', 0.1, 1)
    session_path = tmp_path / 'session.csv'
    session.write_session(session_path, columns, columns.comments)
    posture_path = tmp_path / 'posture.csv'
    result = subprocess.run([str(fixed_sim), '--input', str(session_path), '--output',
                             str(posture_path), *options], capture_output=True, text=True)
    assert result.returncode != 0
    assert 'invalid configuration' in result.stderr and message in result.stderr, result.stderr
    assert not posture_path.exists()
