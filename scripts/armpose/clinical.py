"""Clinical joint angles (ISB, Wu et al. 2005) from the estimator's segment orientations.

    python -m armpose.clinical POSTURE.csv --output CLINICAL.csv [--side right|left]
                               [--thorax-yaw DEG] [--calibration CAL.json] [--summary]

Frames (docs/clinical.md has the figures in words):
- robot base: z up; the estimator's upper-arm frame has z along the humerus towards the
  shoulder and x-z as the elbow plane (x towards the wrist with a right-angled elbow); the
  forearm frame is the upper-arm frame turned by qe = qy(theta4), x along the forearm; the
  hand frame is the robot handle's.
- thorax (ISB): X anterior = the base x turned about z by `thorax_yaw`, Y = z up,
  Z = X x Y, which points to the patient's right. The humerus, forearm and hand get their
  ISB axes from the estimator's frames by one fixed permutation each (C below), so the
  clinical zero is the anatomical position: arm hanging, elbow extended, palm forward.

Angles, degrees, right-arm signs:
- humerus in thorax, Y-X-Y: elv_angle (plane of elevation, 0 abduction in the frontal
  plane, 90 forward flexion), shoulder_elv (elevation, positive away from the side; ISB's
  own X angle is its negative), shoulder_rot (axial, internal rotation positive);
- forearm in humerus: elbow_flexion about Z (0 extended), pro_sup about the forearm's Y
  (pronation positive from the supinated anatomical position);
- hand in the pronated forearm, Z-X: flexion (palmar flexion positive), deviation about X
  (ulnar positive).
A left arm is turned into the right arm's mirror image (reflection through the sagittal
plane) before the same decomposition, so each angle keeps its anatomical meaning.

Continuity: each Euler triple takes, sample by sample, the branch nearest the previous one
(as the firmware's theta2/theta6); where the elevation is within GIMBAL_DEG of 0 or 180 deg
(only plane + axial is defined) the plane is held and FLAG_GIMBAL_SHOULDER is set; wrist
flexion within GIMBAL_DEG of +-90 sets FLAG_GIMBAL_WRIST.
"""
import argparse
import json
import math
import sys

import numpy as np

from armpose import kinematics, quat as Q, session as session_io

ANGLES = ('elv_angle', 'shoulder_elv', 'shoulder_rot', 'elbow_flexion', 'pro_sup',
          'deviation', 'flexion')
LABELS = {
    'elv_angle': 'plane of elevation',
    'shoulder_elv': 'elevation',
    'shoulder_rot': 'axial rotation (internal +)',
    'elbow_flexion': 'elbow flexion',
    'pro_sup': 'pronation (+) / supination',
    'deviation': 'ulnar (+) / radial deviation',
    'flexion': 'wrist flexion (+) / extension',
}
SIDES = ('right', 'left')
GIMBAL_DEG = 1.0                  # the firmware's gimbal_flag_rad
FLAG_GIMBAL_SHOULDER = 1          # clinical flags (bits of the `flags` column)
FLAG_GIMBAL_WRIST = 2
CLINICAL_FLAG_NAMES = {FLAG_GIMBAL_SHOULDER: 'shoulder gimbal (elevation near 0/180)',
                       FLAG_GIMBAL_WRIST: 'wrist gimbal (flexion near +-90)'}
# Estimator status bits carried through for the summary (docs/estimator.md, "Status word").
ESTIMATOR_FLAG_NAMES = {4: 'gyro-only', 8: 'out of reach', 16: 'theta2 gimbal',
                        32: 'theta6 gimbal', 64: 'input rejected', 512: 'restarted',
                        1024: 'pose stale', 2048: 'model mismatch'}
CLINICAL_SHIFT = 16               # clinical bits sit above the estimator's 16 bits

# ISB axes (columns X, Y, Z) in the estimator's upper-arm frame: X = x, Y = z, Z = -y.
C_UPPER = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
# In the forearm and hand frames (x along the forearm, distal): X = z, Y = -x, Z = -y, the
# upper-arm's axes at full extension (theta4 = pi/2).
C_FOREARM = Q.matrix(Q.qy(-np.pi / 2)) @ C_UPPER
# Reflection through the sagittal plane, in ISB coordinates.
MIRROR = np.diag([1.0, 1.0, -1.0])


def thorax_matrix(thorax_yaw_rad=0.0):
    """Thorax ISB axes (columns) in the robot base frame."""
    return Q.matrix(Q.qz(thorax_yaw_rad)) @ C_UPPER


def _mirror(rotations):
    return MIRROR @ rotations @ MIRROR


def segment_matrices(qs, qe, qw, thorax_yaw_rad=0.0, side='right'):
    """Relative ISB rotations (..., 3, 3): humerus in thorax, ulna-side forearm in humerus,
    hand in that forearm; for a left arm the right arm's mirror images."""
    if side not in SIDES:
        raise ValueError(f'side must be one of {SIDES}, got {side!r}')
    rs, re, rw = Q.matrix(qs), Q.matrix(qe), Q.matrix(qw)
    thorax = thorax_matrix(thorax_yaw_rad)
    humerus = thorax.T @ rs @ C_UPPER
    elbow = C_UPPER.T @ re @ C_FOREARM
    wrist = C_FOREARM.T @ rw @ C_FOREARM
    if side == 'left':
        humerus, elbow, wrist = _mirror(humerus), _mirror(elbow), _mirror(wrist)
    return humerus, elbow, wrist


TWO_PI = 2.0 * math.pi


def _nearest(angle, reference):
    return angle + TWO_PI * round((reference - angle) / TWO_PI)


def _follow(primary, twin, solve_locked, locked, previous, first):
    """Per sample, the branch (primary or twin, each angle shifted by whole turns) nearest
    the previous sample's triple; a locked sample (gimbal) is solved by solve_locked(i,
    previous). The first sample without a previous one takes first(i). Plain floats in the
    loop: it is the only part that cannot be done on whole arrays."""
    out = np.empty_like(primary)
    p_rows, t_rows = primary.tolist(), twin.tolist()
    prev = None if previous is None else [float(v) for v in previous]
    for i in range(len(p_rows)):
        if locked[i]:
            best = solve_locked(i, prev)
        elif prev is None:
            best = first(i)
        else:
            best, best_distance = None, math.inf
            for cand in (p_rows[i], t_rows[i]):
                cand = [_nearest(c, q) for c, q in zip(cand, prev)]
                distance = sum((c - q) ** 2 for c, q in zip(cand, prev))
                if distance < best_distance:
                    best, best_distance = cand, distance
        out[i] = best
        prev = list(best)
    return out, prev


def humerus_angles(rotations, gimbal_rad=np.deg2rad(GIMBAL_DEG), state=None):
    """(N, 3) plane, elevation, axial (rad) and the gimbal mask, of Y-X-Y rotations.

    Turning Y to z and X to x makes Y-X-Y the zxz of the kinematics (theta1-3), solved the
    same way: branch nearest the previous sample, and at lock the first angle held (as
    kinematics.zxz_from_quat and the firmware); ISB's X angle is minus the elevation.
    """
    rotations = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    quats = quat_from_matrix(C_UPPER @ rotations @ C_UPPER.T)
    q0, q1, q2, q3 = quats.T
    s, c = np.hypot(q1, q2), np.hypot(q0, q3)
    l2 = 2.0 * np.arctan2(s, c)
    total, difference = 2.0 * np.arctan2(q3, q0), 2.0 * np.arctan2(q2, q1)
    primary = np.stack([0.5 * (total + difference), l2, 0.5 * (total - difference)], -1)
    twin = primary + np.array([np.pi, 0.0, np.pi])
    twin[:, 1] = -l2
    epsilon = 1e-4                       # kinematics.zxz_from_quat's lock threshold
    locked = (s < epsilon) | (c < epsilon)

    def solve_locked(i, prev):
        zxz, _ = kinematics.zxz_from_quat(quats[i], prev)
        if prev is None and zxz[1] > 0:
            # The same rotation with the elevation >= 0, as first() gives.
            zxz = [_nearest(zxz[0] + np.pi, 0.0), -zxz[1], _nearest(zxz[2] + np.pi, 0.0)]
        return [float(v) for v in zxz]

    def first(i):
        # Elevation >= 0 (zxz's second angle <= 0), the other two in (-pi, pi].
        return [_nearest(twin[i, 0], 0.0), float(twin[i, 1]), _nearest(twin[i, 2], 0.0)]

    previous = None if state is None else state.get('humerus')
    out, last = _follow(primary, twin, solve_locked, locked, previous, first)
    if state is not None:
        state['humerus'] = last
    gimbal = np.abs(np.sin(out[:, 1])) < np.sin(gimbal_rad)
    out[:, 1] = -out[:, 1]
    return out, gimbal


def elbow_flexion(rotations, state=None):
    """Flexion about Z (rad) of the hinge rotations, unwrapped over time."""
    rotations = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    flexion = np.unwrap(np.arctan2(rotations[:, 1, 0], rotations[:, 0, 0]))
    if state is not None and len(flexion):
        if state.get('elbow') is not None:
            flexion = _nearest(flexion[0], state['elbow']) - flexion[0] + flexion
        state['elbow'] = float(flexion[-1])
    return flexion


def wrist_angles(rotations, gimbal_rad=np.deg2rad(GIMBAL_DEG), state=None):
    """(N, 3) pronation, flexion, deviation (rad) of R = Ry(ps) Rz(flex) Rx(dev), nearest
    branch sample by sample, and the mask of flexion near +-90 deg."""
    r = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    sb = np.clip(r[:, 1, 0], -1.0, 1.0)
    cb = np.hypot(r[:, 0, 0], r[:, 2, 0])
    b = np.arctan2(sb, cb)
    a = np.arctan2(-r[:, 2, 0], r[:, 0, 0])
    c = np.arctan2(-r[:, 1, 2], r[:, 1, 1])
    primary = np.stack([a, b, c], -1)
    twin = np.stack([a + np.pi, np.pi - b, c + np.pi], -1)
    locked = cb < 1e-9
    combined = np.arctan2(r[:, 0, 2], r[:, 2, 2])

    def solve_locked(i, prev):
        # Only ps + dev (flexion +90) or ps - dev (-90) is defined: hold pronation.
        held = 0.0 if prev is None else prev[0]
        dev = combined[i] - held if sb[i] > 0 else held - combined[i]
        cand = [held, float(b[i]), float(dev)]
        return cand if prev is None else [cand[0], _nearest(cand[1], prev[1]),
                                          _nearest(cand[2], prev[2])]

    def first(i):
        return [_nearest(float(v), 0.0) for v in primary[i]]

    previous = None if state is None else state.get('wrist')
    out, last = _follow(primary, twin, solve_locked, locked, previous, first)
    if state is not None:
        state['wrist'] = last
    return out, cb < np.sin(gimbal_rad)


def quat_from_matrix(m):
    """Unit quaternions (scalar first) of rotation matrices (N, 3, 3), Shepperd's method:
    each from the largest of the four diagonal combinations, for accuracy."""
    m = np.asarray(m, dtype=float)
    flat = m.reshape(-1, 3, 3)
    r = {(i, j): flat[:, i, j] for i in range(3) for j in range(3)}
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    choice = np.argmax(np.stack([trace, r[0, 0], r[1, 1], r[2, 2]], -1), -1)
    out = np.empty((len(flat), 4))
    with np.errstate(invalid='ignore', divide='ignore'):
        s = 2.0 * np.sqrt(np.maximum(1.0 + trace, 0.0))
        cand0 = np.stack([0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s,
                          (r[1, 0] - r[0, 1]) / s], -1)
        s = 2.0 * np.sqrt(np.maximum(1.0 + r[0, 0] - r[1, 1] - r[2, 2], 0.0))
        cand1 = np.stack([(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s,
                          (r[0, 2] + r[2, 0]) / s], -1)
        s = 2.0 * np.sqrt(np.maximum(1.0 - r[0, 0] + r[1, 1] - r[2, 2], 0.0))
        cand2 = np.stack([(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s,
                          (r[1, 2] + r[2, 1]) / s], -1)
        s = 2.0 * np.sqrt(np.maximum(1.0 - r[0, 0] - r[1, 1] + r[2, 2], 0.0))
        cand3 = np.stack([(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s,
                          (r[1, 2] + r[2, 1]) / s, 0.25 * s], -1)
    for k, cand in enumerate((cand0, cand1, cand2, cand3)):
        out[choice == k] = cand[choice == k]
    return Q.normalise(out).reshape(m.shape[:-2] + (4,))


def clinical_angles(qs, qe, qw, thorax_yaw_rad=0.0, side='right', state=None):
    """{angle name: degrees (N,)} and the clinical flags (N,) of segment quaternions.

    `state` (a dict, updated) carries the branches from one call to the next, for samples
    that arrive one at a time."""
    # The posture file's 9 decimals leave |q| off 1 by ~1e-7; R(q) assumes a unit q.
    qs, qe, qw = (Q.normalise(np.asarray(q, dtype=float).reshape(-1, 4)) for q in (qs, qe, qw))
    humerus, elbow, wrist = segment_matrices(qs, qe, qw, thorax_yaw_rad, side)
    shoulder, shoulder_gimbal = humerus_angles(humerus, state=state)
    flexion = elbow_flexion(elbow, state=state)
    hand, wrist_gimbal = wrist_angles(wrist, state=state)
    angles = {
        'elv_angle': shoulder[:, 0], 'shoulder_elv': shoulder[:, 1],
        'shoulder_rot': shoulder[:, 2], 'elbow_flexion': flexion,
        'pro_sup': hand[:, 0], 'deviation': hand[:, 2], 'flexion': hand[:, 1],
    }
    flags = (np.where(shoulder_gimbal, FLAG_GIMBAL_SHOULDER, 0)
             | np.where(wrist_gimbal, FLAG_GIMBAL_WRIST, 0)).astype(np.int64)
    return {name: np.rad2deg(angles[name]) for name in ANGLES}, flags


class Stream:
    """Clinical angles of samples one at a time, continuous as in a whole file."""

    def __init__(self, thorax_yaw_deg=0.0, side='right'):
        self.thorax_yaw_rad = np.deg2rad(thorax_yaw_deg)
        self.side = side
        self.state = {}

    def update(self, qs, qe, qw):
        """({angle: degrees}, clinical flags) of one sample."""
        angles, flags = clinical_angles(np.asarray(qs)[None], np.asarray(qe)[None],
                                        np.asarray(qw)[None], self.thorax_yaw_rad, self.side,
                                        self.state)
        return {k: float(v[0]) for k, v in angles.items()}, int(flags[0])


def rotations_from_angles(angles_deg, side='right'):
    """The inverse map: relative ISB rotations (humerus in thorax, forearm in humerus, hand
    in forearm) of clinical angles (dict of arrays, degrees). For the models and tests."""
    a = {k: np.deg2rad(np.asarray(v, dtype=float)) for k, v in angles_deg.items()}
    ry = lambda x: Q.matrix(Q.qy(x))
    rx = lambda x: Q.matrix(Q.qx(x))
    rz = lambda x: Q.matrix(Q.qz(x))
    humerus = ry(a['elv_angle']) @ rx(-a['shoulder_elv']) @ ry(a['shoulder_rot'])
    elbow = rz(a['elbow_flexion'])
    wrist = ry(a['pro_sup']) @ rz(a['flexion']) @ rx(a['deviation'])
    if side == 'left':
        humerus, elbow, wrist = _mirror(humerus), _mirror(elbow), _mirror(wrist)
    return humerus, elbow, wrist


def from_posture(posture, thorax_yaw_deg=0.0, side='right'):
    """Clinical columns (t, the angles in degrees, flags) of a posture table; flags carry
    the estimator's status word in bits 0-15 and the clinical gimbal bits above it."""
    qs, qe, qw = (np.stack([posture[f'{k}{i}'] for i in range(4)], -1)
                  for k in ('qs', 'qe', 'qw'))
    finite = np.all(np.isfinite(np.concatenate([qs, qe, qw], -1)), -1)
    angles = {name: np.full(len(qs), np.nan) for name in ANGLES}
    flags = np.zeros(len(qs), dtype=np.int64)
    if np.any(finite):
        values, clinical_flags = clinical_angles(qs[finite], qe[finite], qw[finite],
                                                 np.deg2rad(thorax_yaw_deg), side)
        for name in ANGLES:
            angles[name][finite] = values[name]
        flags[finite] = clinical_flags
    estimator = np.asarray(posture.get('flags', np.zeros(len(qs))), dtype=np.int64) & 0xFFFF
    columns = {'t': np.asarray(posture['t'], dtype=float)}
    columns.update({f'{name}_deg': angles[name] for name in ANGLES})
    columns['flags'] = estimator | (flags << CLINICAL_SHIFT)
    return columns


def flag_masks(flags):
    """{label: boolean mask} of the flags column of from_posture."""
    flags = np.asarray(flags, dtype=np.int64)
    masks = {label: (flags & bit) != 0 for bit, label in ESTIMATOR_FLAG_NAMES.items()}
    masks.update({label: ((flags >> CLINICAL_SHIFT) & bit) != 0
                  for bit, label in CLINICAL_FLAG_NAMES.items()})
    return masks


def summary(columns):
    """Range of motion, peak speed and flag time of clinical columns, as a dict."""
    t = np.asarray(columns['t'], dtype=float)
    out = {'duration_s': float(t[-1] - t[0]) if len(t) > 1 else 0.0, 'samples': int(len(t)),
           'angles': {}, 'flags_s': {}}
    dt = np.diff(t)
    for name in ANGLES:
        values = np.asarray(columns[f'{name}_deg'], dtype=float)
        ok = np.isfinite(values)
        entry = {'label': LABELS[name]}
        if np.any(ok):
            entry.update(min_deg=float(np.min(values[ok])), max_deg=float(np.max(values[ok])))
            entry['range_deg'] = entry['max_deg'] - entry['min_deg']
            if len(t) > 1:
                # Speeds from a 10 ms central difference: the 1 kHz sample-to-sample
                # difference would report the sensor noise, not the movement.
                step = max(1, int(round(0.01 / np.median(dt)))) if np.all(dt > 0) else 1
                speed = np.abs(values[2 * step:] - values[:-2 * step]) / (
                    t[2 * step:] - t[:-2 * step]) if len(t) > 2 * step else np.array([])
                good = np.isfinite(speed)
                entry['peak_speed_dps'] = float(np.max(speed[good])) if np.any(good) else 0.0
        out['angles'][name] = entry
    period = np.concatenate([dt, dt[-1:]]) if len(t) > 1 else np.zeros(len(t))
    for label, mask in flag_masks(columns['flags']).items():
        out['flags_s'][label] = float(np.sum(period[mask]))
    return out


def format_summary(result):
    lines = [f"clinical summary: {result['samples']} samples, {result['duration_s']:.2f} s",
             f"  {'angle':<16} {'min':>8} {'max':>8} {'range':>8} {'peak speed':>12}"]
    for name, entry in result['angles'].items():
        if 'min_deg' not in entry:
            lines.append(f'  {name:<16} no data')
            continue
        lines.append(f"  {name:<16} {entry['min_deg']:8.1f} {entry['max_deg']:8.1f} "
                     f"{entry['range_deg']:8.1f} {entry.get('peak_speed_dps', 0.0):8.1f} deg/s")
    lines.append('  time flagged: ' + ', '.join(f'{label} {seconds:.3f} s' for label, seconds
                                                 in result['flags_s'].items()))
    return '\n'.join(lines)


def write_clinical(path, columns, comments=()):
    session_io.write_session(path, columns, comments)


def settings_from_calibration(path):
    """thorax_yaw_deg and side from a calibration JSON that carries them (else defaults)."""
    if not path:
        return {}
    data = json.loads(open(path, encoding='utf-8').read())
    out = {}
    if 'thorax_yaw_deg' in data:
        out['thorax_yaw_deg'] = float(data['thorax_yaw_deg'])
    if 'side' in data:
        out['side'] = str(data['side'])
    return out


def add_patient_arguments(parser):
    parser.add_argument('--side', choices=SIDES, default=None,
                        help='which arm (default right; a left arm is mirrored)')
    parser.add_argument('--thorax-yaw', type=float, default=None, metavar='DEG',
                        help="the patient's facing direction: the robot's x turned about "
                             "the vertical by DEG (default 0)")


def patient_settings(side=None, thorax_yaw_deg=None, calibration=None):
    """side and thorax yaw: the options given win over the calibration file's (a path), then
    the defaults."""
    settings = {'side': 'right', 'thorax_yaw_deg': 0.0}
    settings.update(settings_from_calibration(calibration))
    if side:
        settings['side'] = side
    if thorax_yaw_deg is not None:
        settings['thorax_yaw_deg'] = thorax_yaw_deg
    return settings


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m armpose.clinical',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('posture', help='posture CSV (armpose-sim --output)')
    parser.add_argument('--output', '-o', help='clinical CSV to write')
    parser.add_argument('--calibration', help='calibration JSON (side, thorax_yaw_deg if set)')
    parser.add_argument('--summary-json', help='write the summary as JSON here')
    parser.add_argument('--quiet', action='store_true', help='do not print the summary')
    add_patient_arguments(parser)
    args = parser.parse_args(argv)
    settings = patient_settings(args.side, args.thorax_yaw, args.calibration)
    posture = session_io.read_posture(args.posture)
    columns = from_posture(posture, settings['thorax_yaw_deg'], settings['side'])
    if args.output:
        write_clinical(args.output, columns, [
            f"clinical: side={settings['side']} thorax_yaw_deg={settings['thorax_yaw_deg']:g} "
            f'convention=ISB(Wu2005) units=deg',
            f'flags: bits 0-15 estimator status word, bit {CLINICAL_SHIFT} shoulder gimbal, '
            f'bit {CLINICAL_SHIFT + 1} wrist gimbal'])
    result = summary(columns)
    result.update(settings)
    if args.summary_json:
        with open(args.summary_json, 'w', encoding='utf-8') as handle:
            json.dump(result, handle, indent=2)
    if not args.quiet:
        print(format_summary(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
