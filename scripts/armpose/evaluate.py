"""Compare an estimated posture file with the truth columns of a simulated session.

    python -m armpose.evaluate --session S.csv --posture P.csv [--settle 2.0] [--plots DIR]
                               [--json OUT.json] [--calibration CAL.json]
    python -m armpose.evaluate --session S.csv --calibration CAL.json

Errors are computed after the settle window (t >= t0 + settle) unless said otherwise; a
non-finite estimate makes the metrics it enters non-finite rather than being skipped.

Joint angles are compared on the truth's zxz branch: per sample, an estimated
(theta1, theta2, theta3) or its twin (theta1 + pi, -theta2, theta3 + pi), whichever is closer
to the truth (the same rotation; likewise theta5-7). Where the true theta2 (theta6) is within
GIMBAL_ZONE_DEG of 0 or pi, theta1 and theta3 alone are ill-conditioned (at 0 only their sum
is defined, and any split of it is the same rotation): there they are left out of the joint
scores, and the report adds the error of their defined combination there (theta1 + theta3
near 0, theta1 - theta3 near pi) and theta1, theta3 scored elsewhere. The rotation itself is
scored everywhere by the Q_s error.

Model mismatch (flag bit 11): when the session has a slip or the posture raises the bit, the
report adds when it was first raised at or after the slip's start and how often it was raised
before it (false alarms, from the first sample). --calibration scores a calibration file
against the session's true patient (simulate.truth_parameters): lengths and positions in mm,
the mount as a rotation angle in degrees, the gyro bias in rad/s.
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
from . import simulate

BIAS_SETTLED_RAD_S = 2e-3
JOINTS = [f'theta{i}' for i in range(1, 8)]
AXES = ('x', 'y', 'z')
# theta2 = 5 deg amplifies an attitude error into theta1 and theta3 by 1 / sin(5 deg) = 11.5.
GIMBAL_ZONE_DEG = 5.0
MODEL_MISMATCH_BIT = 11
CALIBRATION_LENGTHS = ('upper_arm_m', 'forearm_m')
CALIBRATION_POSITIONS = ('shoulder_m', 'accel_a_m', 'accel_b_m')


def _stack(columns, prefix, suffixes):
    return np.stack([np.asarray(columns[prefix + s], dtype=float) for s in suffixes], axis=-1)


def wrap_angle(angle):
    """Angle difference mapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def _rms(values, axis=None):
    return np.sqrt(np.mean(np.square(values), axis=axis))


def joint_difference_rms_deg(a, b, settle_s=2.0):
    """Per-joint RMS (deg) of the wrapped difference of two posture files after settle_s."""
    settled = np.asarray(a['t']) >= settle_s
    return {joint: float(np.degrees(_rms(wrap_angle(np.asarray(a[joint]) -
                                                    np.asarray(b[joint]))[settled])))
            for joint in JOINTS}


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


def align_branches(theta, true_theta):
    """theta (..., 7) with each zxz triple (1-3, 5-7) on the truth's branch, per sample.

    (l1, l2, l3) and (l1 + pi, -l2, l3 + pi) are one rotation; the twin is taken only where
    it is strictly closer to the truth (sum of squared wrapped differences), so an estimate
    on the truth's branch is returned bit for bit.
    """
    theta = np.array(theta, dtype=float)
    aligned = theta.copy()
    for first in (0, 4):
        part = slice(first, first + 3)
        own, truth = theta[..., part], np.asarray(true_theta, dtype=float)[..., part]
        twin = own + np.array([np.pi, 0.0, np.pi])
        twin[..., 1] = -own[..., 1]
        with np.errstate(invalid='ignore'):
            closer = (np.sum(wrap_angle(twin - truth) ** 2, axis=-1)
                      < np.sum(wrap_angle(own - truth) ** 2, axis=-1))
        aligned[..., part] = np.where(closer[..., None], twin, own)
    return aligned


def gimbal_zone(true_theta):
    """(samples, 7) mask, True where a joint is scored: theta1 and theta3 (theta5, theta7) not
    where the true theta2 (theta6) has |sin| below sin(GIMBAL_ZONE_DEG)."""
    true_theta = np.asarray(true_theta, dtype=float)
    scored = np.ones(true_theta.shape, dtype=bool)
    limit = np.sin(np.deg2rad(GIMBAL_ZONE_DEG))
    for first in (0, 4):
        defined = ~(np.abs(np.sin(true_theta[:, first + 1])) < limit)
        scored[:, first] &= defined
        scored[:, first + 2] &= defined
    return scored


def gimbal_metrics(theta, true_theta, settled):
    """Scores near the zxz singularities, or {} when the truth never comes near them.

    Per triple (shoulder 1-3, wrist 5-7) whose true middle angle has |sin| below
    sin(GIMBAL_ZONE_DEG) in an evaluated sample: the sample count, the rms (deg) of the
    defined combination's error there (first + third angle with the middle one near 0,
    first - third near pi) and the rms of the first and third angles outside the zone.
    theta must be branch-aligned (align_branches).
    """
    metrics = {}
    scored = gimbal_zone(true_theta)
    for name, first in (('shoulder', 0), ('wrist', 4)):
        middle = true_theta[:, first + 1]
        zone = settled & ~scored[:, first]
        if not np.any(zone):
            continue
        near_pi = np.cos(middle) < 0.0
        sign = np.where(near_pi, -1.0, 1.0)
        combined = (wrap_angle((theta[:, first] + sign * theta[:, first + 2])
                               - (true_theta[:, first] + sign * true_theta[:, first + 2])))
        outside = settled & ~zone
        metrics[f'{name}_gimbal_samples'] = int(np.sum(zone))
        metrics[f'{name}_gimbal_combined_rms_deg'] = float(_rms(np.rad2deg(combined[zone])))
        for joint in (first, first + 2):
            error = np.rad2deg(wrap_angle(theta[outside, joint] - true_theta[outside, joint]))
            metrics.setdefault('joint_rms_deg_outside_gimbal', {})[JOINTS[joint]] = (
                float(_rms(error)) if error.size else float('nan'))
    if metrics:
        metrics['gimbal_zone_deg'] = GIMBAL_ZONE_DEG
    return metrics


def _episodes(raised):
    """Number of separate runs of True."""
    raised = np.asarray(raised, dtype=bool)
    if raised.size == 0:
        return 0
    return int(raised[0]) + int(np.sum(raised[1:] & ~raised[:-1]))


def mismatch_timing(t, flags, slip):
    """When flag bit 11 (model mismatch) was raised, relative to a slip (None: no slip).

    Over the whole run, settle window included: raised_samples, raised_episodes,
    first_raised_s (NaN if never). With a slip also slip_t_s, slip_end_s,
    first_raised_after_slip_s and delay_s (from the slip's start; NaN if never raised after
    it) and false_alarm_samples / false_alarm_episodes (raised before the slip started).
    Without a slip every raised sample is a false alarm.
    """
    t = np.asarray(t, dtype=float)
    raised = ((np.asarray(flags, dtype=np.int64) >> MODEL_MISMATCH_BIT) & 1).astype(bool)
    result = {'raised_samples': int(np.sum(raised)), 'raised_episodes': _episodes(raised),
              'first_raised_s': float(t[np.argmax(raised)]) if np.any(raised) else float('nan')}
    if slip is None:
        result['false_alarm_samples'] = result['raised_samples']
        result['false_alarm_episodes'] = result['raised_episodes']
        return result
    before = t < slip['t_s']
    after = raised & ~before
    first = float(t[np.argmax(after)]) if np.any(after) else float('nan')
    result.update({'slip_t_s': float(slip['t_s']),
                   'slip_end_s': float(slip['t_s'] + slip['duration_s']),
                   'first_raised_after_slip_s': first,
                   'delay_s': first - float(slip['t_s']),
                   'false_alarm_samples': int(np.sum(raised & before)),
                   'false_alarm_episodes': _episodes(raised & before)})
    return result


def _calibration_vector(calibration, key, size, source):
    try:
        values = np.array(calibration[key], dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f'{source}: {key}: expected {size} numbers, got '
                         f'{calibration[key]!r}') from None
    if values.size != size:
        raise ValueError(f'{source}: {key}: expected {size} numbers, got {values.size}')
    return values


def calibration_errors(calibration, truth, source='calibration'):
    """Errors of a calibration (the calibration file's dict) against truth_parameters().

    Keys the file holds are scored, others left out: upper_arm_mm, forearm_mm (estimate -
    truth, signed); shoulder_mm, accel_a_mm, accel_b_mm (norm of the error vector) with
    *_components_mm; mount_deg (rotation angle between the two, either sign of the
    quaternion); gyro_bias_rad_s (norm) with gyro_bias_components_rad_s. With a slip, the
    mount and points are also scored against their values after it (*_after_slip).
    """
    errors = {}
    for key in CALIBRATION_LENGTHS:
        if key in calibration:
            value = _calibration_vector(calibration, key, 1, source)[0]
            errors[key[:-2] + '_mm'] = 1e3 * float(value - truth[key])
    slip = truth.get('slip')
    for key in CALIBRATION_POSITIONS:
        if key in calibration:
            value = _calibration_vector(calibration, key, 3, source)
            difference = 1e3 * (value - truth[key])
            errors[key[:-2] + '_mm'] = float(np.linalg.norm(difference))
            errors[key[:-2] + '_components_mm'] = difference.tolist()
            if slip is not None and key != 'shoulder_m':
                errors[key[:-2] + '_mm_after_slip'] = float(
                    1e3 * np.linalg.norm(value - slip[key + '_after']))
    if 'mount' in calibration:
        mount = _calibration_vector(calibration, 'mount', 4, source)
        norm = np.linalg.norm(mount)
        if not norm > 0.0:
            raise ValueError(f'{source}: mount: a zero quaternion')
        errors['mount_deg'] = float(np.rad2deg(Q.angle_between(mount / norm, truth['mount'])))
        if slip is not None:
            errors['mount_deg_after_slip'] = float(
                np.rad2deg(Q.angle_between(mount / norm, slip['mount_after'])))
    if 'gyro_bias_radps' in calibration and truth.get('gyro_bias_radps') is not None:
        difference = (_calibration_vector(calibration, 'gyro_bias_radps', 3, source)
                      - truth['gyro_bias_radps'])
        errors['gyro_bias_rad_s'] = float(np.linalg.norm(difference))
        errors['gyro_bias_components_rad_s'] = difference.tolist()
    return errors


def session_truth(session_cols):
    """truth_parameters of a session (None without the simulator's comment lines), with the
    gyro bias taken from the true_bias columns when they are there."""
    truth = simulate.truth_parameters(getattr(session_cols, 'comments', ()))
    if truth is not None and all(f'true_bias_{a}' in session_cols for a in AXES) \
            and len(session_cols['true_bias_x']):
        truth['gyro_bias_radps'] = np.array([float(session_cols[f'true_bias_{a}'][0])
                                             for a in AXES])
    return truth


def evaluate(session_cols, posture_cols, settle_s=2.0):
    """Metrics of posture_cols (posture file columns) against session_cols (with truth).

    Returns a dict: joint_rms_deg / joint_max_deg (per joint, wrapped to +-pi), qs_/qe_/qw_
    error rms and max (deg, quat.angle_between of the normalised estimate), qs_norm_error_max,
    bias_error_rms_rad_s / bias_error_max_rad_s (vector norm),
    bias_error_rms_components_rad_s (pooled over the components), bias_settle_time_s (max-axis
    error below BIAS_SETTLED_RAD_S from then on, over the whole run), qs_highpass_noise (see
    highpass_noise), flag_counts {bit: count} and flag_fractions over the whole run,
    nonfinite_count (all posture values) and nonfinite_by_column. Joint errors are
    branch-aligned (align_branches) and leave out theta1, theta3 (theta5, theta7) where the
    truth is near a zxz singularity (gimbal_zone); gimbal_metrics' keys join then,
    model_mismatch (mismatch_timing) when the session has a slip or the posture raises flag
    bit 11.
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

    theta = align_branches(_stack(posture_cols, 'theta', '1234567'), true_theta)
    joint_error = np.rad2deg(wrap_angle(theta - true_theta))[settled]
    # Each joint over the samples where it is defined (gimbal_zone); a joint with none left
    # scores NaN.
    scored = gimbal_zone(true_theta)[settled]
    joint_rms, joint_max = [], []
    for j in range(7):
        error = joint_error[scored[:, j], j]
        joint_rms.append(float(_rms(error)) if error.size else float('nan'))
        joint_max.append(float(np.max(np.abs(error))) if error.size else float('nan'))
    metrics = {
        'samples': int(len(t)),
        'settle_s': float(settle_s),
        'evaluated_samples': int(np.sum(settled)),
        'joint_rms_deg': dict(zip(JOINTS, joint_rms)),
        'joint_max_deg': dict(zip(JOINTS, joint_max)),
        'joint_rms_deg_all': float(_rms(joint_error[scored])),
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

    metrics.update(gimbal_metrics(theta, true_theta, settled))
    truth_parameters = session_truth(session_cols)
    slip = truth_parameters['slip'] if truth_parameters is not None else None
    if slip is not None or MODEL_MISMATCH_BIT in counts:
        metrics['model_mismatch'] = mismatch_timing(t, flags, slip)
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
    for name, middle, first, third in (('shoulder', 'theta2', 'theta1', 'theta3'),
                                       ('wrist', 'theta6', 'theta5', 'theta7')):
        if f'{name}_gimbal_samples' in metrics:
            outside = metrics['joint_rms_deg_outside_gimbal']
            lines.append(f"{middle} within {metrics['gimbal_zone_deg']:g} deg of 0 or pi: "
                         f"{metrics[name + '_gimbal_samples']} samples, {first} +- {third} "
                         f"rms {metrics[name + '_gimbal_combined_rms_deg']:.4f} deg there; "
                         f"{first} / {third} rms elsewhere {outside[first]:.4f} / "
                         f"{outside[third]:.4f} deg")
    if 'model_mismatch' in metrics:
        lines.append(format_mismatch(metrics['model_mismatch']))
    if 'calibration' in metrics:
        lines.append(format_calibration(metrics['calibration']))
    return '\n'.join(lines)


def format_mismatch(timing):
    """One line on flag bit 11's timing (mismatch_timing)."""
    text = (f"model mismatch (bit {MODEL_MISMATCH_BIT}): raised in {timing['raised_samples']} "
            f"samples, {timing['raised_episodes']} episodes")
    if 'slip_t_s' not in timing:
        first = timing['first_raised_s']
        return (text + (f', first at {first:.3f} s' if math.isfinite(first) else '')
                + '; no slip in the session: all false alarms')
    first = timing['first_raised_after_slip_s']
    raised = (f"first at {first:.3f} s, {timing['delay_s']:+.3f} s after the slip's start"
              if math.isfinite(first) else 'never raised after it')
    return (text + f"; slip {timing['slip_t_s']:.3f}-{timing['slip_end_s']:.3f} s: {raised}; "
            f"false alarms before it {timing['false_alarm_samples']} samples, "
            f"{timing['false_alarm_episodes']} episodes")


def format_calibration(errors):
    """The calibration errors (calibration_errors), one line per parameter."""
    lines = ['', 'calibration error']
    for key in ('upper_arm', 'forearm'):
        if f'{key}_mm' in errors:
            lines.append(f"  {key + '_m':<16} {errors[key + '_mm']:+9.3f} mm")
    for key in ('shoulder', 'accel_a', 'accel_b'):
        if f'{key}_mm' in errors:
            parts = ', '.join(f'{v:+.3f}' for v in errors[key + '_components_mm'])
            line = f"  {key + '_m':<16} {errors[key + '_mm']:9.3f} mm ({parts})"
            if f'{key}_mm_after_slip' in errors:
                line += f"; after the slip {errors[key + '_mm_after_slip']:.3f} mm"
            lines.append(line)
    if 'mount_deg' in errors:
        line = f"  {'mount':<16} {errors['mount_deg']:9.4f} deg"
        if 'mount_deg_after_slip' in errors:
            line += f"; after the slip {errors['mount_deg_after_slip']:.4f} deg"
        lines.append(line)
    if 'gyro_bias_rad_s' in errors:
        parts = ', '.join(f'{v:+.3g}' for v in errors['gyro_bias_components_rad_s'])
        lines.append(f"  {'gyro_bias_radps':<16} {errors['gyro_bias_rad_s']:9.3g} rad/s ({parts})")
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
    error = np.rad2deg(wrap_angle(align_branches(theta, true_theta) - true_theta))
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
    parser.add_argument('--posture', help='estimated posture CSV (optional with --calibration)')
    parser.add_argument('--settle', type=float, default=2.0, help='seconds ignored at start')
    parser.add_argument('--plots', help='directory for PNG figures')
    parser.add_argument('--json', help='write the metrics here')
    parser.add_argument('--calibration', metavar='CAL.json',
                        help='score this calibration against the session\'s true patient')
    args = parser.parse_args(argv)
    if args.posture is None and args.calibration is None:
        parser.error('--posture is required (or --calibration alone)')
    if args.posture is None and args.plots:
        parser.error('--plots needs --posture')
    session_cols = session.read_session(
        args.session, required=['t'] + (session.TRUTH_COLUMNS if args.posture else []))
    calibration = None
    if args.calibration:
        truth = session_truth(session_cols)
        if truth is None:
            parser.error(f'{args.session}: no simulator comment lines, so no true patient '
                         'to score a calibration against')
        with open(args.calibration, 'r', encoding='utf-8') as handle:
            try:
                content = json.load(handle)
            except json.JSONDecodeError as error:
                parser.error(f'{args.calibration}: not JSON ({error})')
        if not isinstance(content, dict):
            parser.error(f'{args.calibration}: expected a JSON object')
        try:
            calibration = calibration_errors(content, truth, args.calibration)
        except ValueError as error:
            parser.error(str(error))
    if args.posture is None:
        metrics = {'calibration': calibration}
        print(format_calibration(calibration).lstrip('\n'))
        if args.json:
            write_json(args.json, metrics)
        return 0
    posture_cols = session.read_posture(args.posture)
    metrics = evaluate(session_cols, posture_cols, args.settle)
    if calibration is not None:
        metrics['calibration'] = calibration
    print(format_report(metrics))
    if args.json:
        write_json(args.json, metrics)
    if args.plots:
        for path in plot(session_cols, posture_cols, args.plots, args.settle):
            print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
