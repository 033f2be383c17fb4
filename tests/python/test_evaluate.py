"""Evaluation metrics on postures with known, constructed errors."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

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
