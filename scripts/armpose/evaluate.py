"""Compare an estimated posture file with the truth columns of a simulated session.

    python -m armpose.evaluate --session S.csv --posture P.csv [--settle 2.0] [--plots DIR]
                               [--json OUT.json]

Errors are computed after the settle window (t >= t0 + settle) unless said otherwise; a
non-finite estimate makes the metrics it enters non-finite rather than being skipped.
"""
import argparse
import json
import math
import os
import sys

import numpy as np

from . import kinematics
from . import quat as Q
from . import session

BIAS_SETTLED_RAD_S = 2e-3
JOINTS = [f'theta{i}' for i in range(1, 8)]
AXES = ('x', 'y', 'z')


def _stack(columns, prefix, suffixes):
    return np.stack([np.asarray(columns[prefix + s], dtype=float) for s in suffixes], axis=-1)


def wrap_angle(angle):
    """Angle difference mapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def _rms(values, axis=None):
    return np.sqrt(np.mean(np.square(values), axis=axis))


def sign_continuous(q):
    """Flip quaternion signs so that consecutive samples have a non-negative dot product."""
    q = np.array(q, dtype=float)
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.concatenate([[1.0], np.cumprod(np.where(dots < 0, -1.0, 1.0))])
    return q * flips[:, None]


def highpass_noise(q):
    """White-noise-equivalent rms of a quaternion series.

    The second difference q[k+1] - 2 q[k] + q[k-1] of independent noise of rms s has rms
    sqrt(6) s, while a smooth trajectory leaks only ~h^2 |q''| / sqrt(6): for the true Q_s of
    the simulated scenarios at 1 kHz, 6e-8 (slow), 6e-7 (fast), 2e-6 (wall impacts).
    Returns rms over samples and components of the second difference divided by sqrt(6),
    after making the signs continuous (double cover).
    """
    q = sign_continuous(q)
    if len(q) < 3:
        return float('nan')
    second = q[2:] - 2.0 * q[1:-1] + q[:-2]
    return float(_rms(second) / math.sqrt(6.0))


def settle_time(t, error, threshold):
    """First time (relative to t[0]) after which error stays below threshold.

    0 if it always is, NaN if it never settles (non-finite errors count as unsettled).
    """
    bad = ~(np.asarray(error) < threshold)
    if not np.any(bad):
        return 0.0
    last = int(np.nonzero(bad)[0][-1])
    if last == len(t) - 1:
        return float('nan')
    return float(t[last + 1] - t[0])


def bias_noise_floor(session_cols, settle_s=2.0):
    """RMS after settle_s of an oracle that knows the true rate and takes the bias as the
    running mean of gyro - true rate since t = 0: the gyro noise's own running mean, below
    which no estimator can know the bias."""
    error = np.column_stack([np.asarray(session_cols[f'gyro_{a}'])
                             - session_cols[f'true_gyro_{a}'] - session_cols[f'true_bias_{a}']
                             for a in 'xyz'])
    running = np.cumsum(error, axis=0) / np.arange(1, len(error) + 1)[:, None]
    settled = np.asarray(session_cols['t']) >= settle_s
    return float(np.sqrt(np.mean(np.sum(running[settled] ** 2, axis=1))))


def evaluate(session_cols, posture_cols, settle_s=2.0):
    """Metrics of posture_cols (posture file columns) against session_cols (with truth).

    Returns a dict: joint_rms_deg / joint_max_deg (per joint, wrapped to +-pi), qs_/qe_/qw_
    error rms and max (deg, quat.angle_between of the normalised estimate), qs_norm_error_max,
    bias_error_rms_rad_s / bias_error_max_rad_s (vector norm),
    bias_error_rms_components_rad_s (pooled over the components), bias_settle_time_s (max-axis
    error below BIAS_SETTLED_RAD_S from then on, over the whole run), qs_highpass_noise (see
    highpass_noise), flag_counts {bit: count} and flag_fractions over the whole run,
    nonfinite_count (all posture values) and nonfinite_by_column.
    """
    t = np.asarray(session_cols['t'], dtype=float)
    t_est = np.asarray(posture_cols['t'], dtype=float)
    if len(t_est) != len(t):
        raise ValueError(f'posture has {len(t_est)} rows, session has {len(t)}')
    if len(t) and np.max(np.abs(t_est - t)) > 1e-6:
        row = int(np.argmax(np.abs(t_est - t)))
        raise ValueError(f'posture time {t_est[row]!r} differs from session time {t[row]!r} '
                         f'at row {row}')
    settled = t >= t[0] + settle_s if len(t) else np.zeros(0, dtype=bool)
    if not np.any(settled):
        raise ValueError(f'no samples after the {settle_s} s settle window')

    true_theta = _stack(session_cols, 'true_theta', '1234567')
    _, true_qe, true_qw, _, _, _ = kinematics.forward(true_theta, 1.0, 1.0)
    truth = {'qs': _stack(session_cols, 'true_qs', '0123'), 'qe': true_qe, 'qw': true_qw}
    true_bias = _stack(session_cols, 'true_bias_', AXES)

    theta = _stack(posture_cols, 'theta', '1234567')
    joint_error = np.rad2deg(wrap_angle(theta - true_theta))[settled]
    metrics = {
        'samples': int(len(t)),
        'settle_s': float(settle_s),
        'evaluated_samples': int(np.sum(settled)),
        'joint_rms_deg': dict(zip(JOINTS, _rms(joint_error, axis=0).tolist())),
        'joint_max_deg': dict(zip(JOINTS, np.max(np.abs(joint_error), axis=0).tolist())),
        'joint_rms_deg_all': float(_rms(joint_error)),
    }
    for name in ('qs', 'qe', 'qw'):
        estimate = _stack(posture_cols, name, '0123')
        norm = np.linalg.norm(estimate, axis=-1)
        with np.errstate(invalid='ignore'):       # a non-finite estimate stays NaN
            unit = estimate / norm[:, None]
        angle = np.rad2deg(Q.angle_between(unit, truth[name]))[settled]
        metrics[f'{name}_error_rms_deg'] = float(_rms(angle))
        metrics[f'{name}_error_max_deg'] = float(np.max(angle))
        if name == 'qs':
            metrics['qs_norm_error_max'] = float(np.max(np.abs(norm - 1.0)))
            metrics['qs_highpass_noise'] = highpass_noise(estimate[settled])

    bias_error = _stack(posture_cols, 'bias_', AXES) - true_bias
    bias_norm = np.linalg.norm(bias_error, axis=-1)
    metrics['bias_error_rms_rad_s'] = float(_rms(bias_norm[settled]))
    # The same errors as one RMS pooled over the three components and time: exactly the
    # norm's RMS divided by sqrt(3).
    metrics['bias_error_rms_components_rad_s'] = float(_rms(bias_error[settled]))
    metrics['bias_error_max_rad_s'] = float(np.max(bias_norm[settled]))
    metrics['bias_settle_time_s'] = settle_time(t, np.max(np.abs(bias_error), axis=-1),
                                                BIAS_SETTLED_RAD_S)

    flags = np.asarray(posture_cols['flags'])
    finite_flags = np.isfinite(flags) if flags.dtype.kind == 'f' else np.ones(len(flags), bool)
    flags = np.where(finite_flags, flags, 0).astype(np.int64)
    counts = {}
    for bit in range(64):
        count = int(np.sum((flags >> bit) & 1))
        if count:
            counts[bit] = count
    metrics['flag_counts'] = counts
    metrics['flag_fractions'] = {bit: count / len(t) for bit, count in counts.items()}
    metrics['flagged_samples'] = int(np.sum(flags != 0))

    nonfinite = {}
    for name in session.POSTURE_COLUMNS:
        count = int(np.sum(~np.isfinite(np.asarray(posture_cols[name], dtype=float))))
        if count:
            nonfinite[name] = count
    metrics['nonfinite_by_column'] = nonfinite
    metrics['nonfinite_count'] = int(sum(nonfinite.values()))
    return metrics


def format_report(metrics):
    """A readable table of evaluate()'s metrics."""
    lines = [f"samples {metrics['samples']}, evaluated after {metrics['settle_s']:g} s: "
             f"{metrics['evaluated_samples']}",
             '',
             'joint      rms (deg)   max (deg)']
    for joint in JOINTS:
        lines.append(f"{joint:<9} {metrics['joint_rms_deg'][joint]:10.4f} "
                     f"{metrics['joint_max_deg'][joint]:11.4f}")
    lines.append(f"{'all':<9} {metrics['joint_rms_deg_all']:10.4f}")
    lines.append('')
    lines.append('quaternion rms (deg)   max (deg)')
    for name, label in (('qs', 'Q_s'), ('qe', 'Q_e'), ('qw', 'Q_w')):
        lines.append(f"{label:<9} {metrics[name + '_error_rms_deg']:10.4f} "
                     f"{metrics[name + '_error_max_deg']:11.4f}")
    lines += ['',
              f"Q_s high-pass noise         {metrics['qs_highpass_noise']:.3g}",
              f"Q_s |norm - 1| max          {metrics['qs_norm_error_max']:.3g}",
              f"bias error rms / max        {metrics['bias_error_rms_rad_s']:.3g} / "
              f"{metrics['bias_error_max_rad_s']:.3g} rad/s",
              f"bias error rms, components  {metrics['bias_error_rms_components_rad_s']:.3g} rad/s",
              f"bias settle time (<{BIAS_SETTLED_RAD_S:g})   "
              f"{metrics['bias_settle_time_s']:.3f} s",
              f"non-finite values           {metrics['nonfinite_count']}"
              + (f"  {metrics['nonfinite_by_column']}" if metrics['nonfinite_count'] else ''),
              f"flagged samples             {metrics['flagged_samples']}"]
    for bit, count in sorted(metrics['flag_counts'].items()):
        lines.append(f"  flag bit {bit:<2}               {count:7d}  "
                     f"({100.0 * metrics['flag_fractions'][bit]:.2f} %)")
    return '\n'.join(lines)


def _json_ready(value):
    """Plain JSON types; non-finite numbers become null (JSON has no NaN)."""
    if isinstance(value, dict):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(v) for v in value]
    if isinstance(value, (np.integer, int)) and not isinstance(value, bool):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    return value


def write_json(path, metrics):
    with open(path, 'w', encoding='utf-8') as handle:
        json.dump(_json_ready(metrics), handle, indent=2, sort_keys=True)
        handle.write('\n')


def plot(session_cols, posture_cols, directory, settle_s=2.0):
    """PNG figures in the manner of the paper's Figures 7 and 9; returns their paths."""
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    os.makedirs(directory, exist_ok=True)
    t = np.asarray(session_cols['t'], dtype=float)
    true_theta = _stack(session_cols, 'true_theta', '1234567')
    theta = _stack(posture_cols, 'theta', '1234567')
    settle = t[0] + settle_s
    paths = []

    def save(figure, name):
        figure.tight_layout()
        path = os.path.join(directory, name)
        figure.savefig(path, dpi=100)
        plt.close(figure)
        paths.append(path)

    figure, axes = plt.subplots(7, 1, figsize=(9, 13), sharex=True)
    for i, axis in enumerate(axes):
        axis.plot(t, np.rad2deg(true_theta[:, i]), 'k--', lw=1, label='true')
        axis.plot(t, np.rad2deg(theta[:, i]), 'C0', lw=1, label='estimate')
        axis.set_ylabel(f'θ{i + 1} (°)')
    axes[0].legend(loc='upper right')
    axes[-1].set_xlabel('t (s)')
    save(figure, 'joints.png')

    figure, axes = plt.subplots(7, 1, figsize=(9, 13), sharex=True)
    error = np.rad2deg(wrap_angle(theta - true_theta))
    for i, axis in enumerate(axes):
        axis.plot(t, error[:, i], 'C3', lw=0.8)
        axis.axvline(settle, color='0.6', lw=0.8, ls=':')
        after = t >= settle
        if np.any(after) and np.all(np.isfinite(error[after, i])):
            limit = 1.2 * np.max(np.abs(error[after, i])) + 1e-6
            axis.set_ylim(-limit, limit)
        axis.set_ylabel(f'Δθ{i + 1} (°)')
    axes[-1].set_xlabel('t (s)  (y range: after the settle line)')
    save(figure, 'joint_errors.png')

    figure, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for i, (axis, name) in enumerate(zip(axes, AXES)):
        axis.plot(t, session_cols[f'true_bias_{name}'], 'k--', lw=1, label='true')
        axis.plot(t, posture_cols[f'bias_{name}'], 'C0', lw=1, label='estimate')
        axis.set_ylabel(f'b_{name} (rad/s)')
    axes[0].legend(loc='upper right')
    axes[-1].set_xlabel('t (s)')
    save(figure, 'bias.png')

    _, true_qe, true_qw, _, _, _ = kinematics.forward(true_theta, 1.0, 1.0)
    truths = {'qs': _stack(session_cols, 'true_qs', '0123'), 'qe': true_qe, 'qw': true_qw}
    figure, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for axis, (name, label) in zip(axes, (('qs', 'Q_s'), ('qe', 'Q_e'), ('qw', 'Q_w'))):
        estimate = _stack(posture_cols, name, '0123')
        # Show the estimate on the truth's side of the double cover.
        side = np.where(np.sum(estimate * truths[name], axis=-1) < 0, -1.0, 1.0)
        for k in range(4):
            axis.plot(t, truths[name][:, k], color=f'C{k}', ls='--', lw=1)
            axis.plot(t, side * estimate[:, k], color=f'C{k}', lw=1, label=f'q{k}')
        axis.set_ylabel(f'{label} (dashed: true)')
    axes[0].legend(loc='upper right', ncol=4)
    axes[-1].set_xlabel('t (s)')
    save(figure, 'quaternions.png')
    return paths


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m armpose.evaluate', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--session', required=True, help='simulated session CSV (with truth)')
    parser.add_argument('--posture', required=True, help='estimated posture CSV')
    parser.add_argument('--settle', type=float, default=2.0, help='seconds ignored at start')
    parser.add_argument('--plots', help='directory for PNG figures')
    parser.add_argument('--json', help='write the metrics here')
    args = parser.parse_args(argv)
    session_cols = session.read_session(args.session,
                                        required=['t'] + session.TRUTH_COLUMNS)
    posture_cols = session.read_posture(args.posture)
    metrics = evaluate(session_cols, posture_cols, args.settle)
    print(format_report(metrics))
    if args.json:
        write_json(args.json, metrics)
    if args.plots:
        for path in plot(session_cols, posture_cols, args.plots, args.settle):
            print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
