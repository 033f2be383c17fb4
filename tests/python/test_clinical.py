"""armpose.clinical: ISB angles (Wu et al. 2005) from the estimator's segment quaternions,
held to a second, geometric computation on random postures, to hand-made poses, to the
mirror and thorax-yaw symmetries, and through the command line."""
import os
import subprocess

import numpy as np
import pytest

from armpose import clinical, kinematics, quat as Q, session as session_io

REPO = os.path.normpath(os.path.join(os.path.dirname(__file__), '..', '..'))
RNG_SEED = 20260101


def _posture_quats(theta):
    qs, qe, qw, _, _, _ = kinematics.forward(np.asarray(theta, dtype=float), 0.3, 0.27)
    return qs, qe, qw


def _one(theta, **kwargs):
    """Clinical angles of one posture, with nothing before it to be continuous with."""
    qs, qe, qw = _posture_quats(np.asarray(theta)[None, :])
    angles, flags = clinical.clinical_angles(qs, qe, qw, **kwargs)
    return {k: float(v[0]) for k, v in angles.items()}, int(flags[0])


def _signed_angle(a, b, axis):
    return np.degrees(np.arctan2(np.dot(np.cross(a, b), axis), np.dot(a, b)))


def geometric_angles(theta, yaw_rad=0.0):
    """The right-arm angles by another route: the anatomical axes as vectors in the base
    frame, the angles from dot products and signed angles between them."""
    qs, qe, qw = (q[0] for q in _posture_quats(np.asarray(theta)[None, :]))
    turn = Q.matrix(Q.qz(yaw_rad))
    anterior, up = turn @ [1.0, 0.0, 0.0], np.array([0.0, 0.0, 1.0])
    right = np.cross(anterior, up)
    rs = Q.matrix(qs)
    rf = rs @ Q.matrix(qe)
    rh = rf @ Q.matrix(qw)
    # Humerus: Y up its shaft (the upper-arm z), X = the upper-arm x, Z = -y.
    hx, hy, hz = rs[:, 0], rs[:, 2], -rs[:, 1]
    distal = -hy
    elevation = np.degrees(np.arccos(np.clip(np.dot(distal, -up), -1, 1)))
    plane = np.degrees(np.arctan2(np.dot(distal, anterior), np.dot(distal, right)))
    # Axial: from where X would be after the plane and elevation alone to where it is.
    p, e = np.radians(plane), np.radians(elevation)
    base = np.column_stack([anterior, up, right])
    swing = base @ Q.matrix(Q.qy(p)) @ Q.matrix(Q.qx(-e))
    axial = _signed_angle(swing[:, 0], hx, hy)
    # Forearm (ulna side): Y = -x of the forearm frame, X = its z.
    fy, fx, fz = -rf[:, 0], rf[:, 2], -rf[:, 1]
    elbow = _signed_angle(-hy, -fy, hz)
    # Hand: X_hand = z of the hand frame; Y_hand = -x.
    hand_x, hand_y = rh[:, 2], -rh[:, 0]
    flexion = np.degrees(np.arcsin(np.clip(np.dot(hand_x, fy), -1, 1)))
    pronation = np.degrees(np.arctan2(-np.dot(hand_x, fz), np.dot(hand_x, fx)))
    a, b = np.radians(pronation), np.radians(flexion)
    forearm = np.column_stack([fx, fy, fz])
    intermediate = forearm @ Q.matrix(Q.qy(a)) @ Q.matrix(Q.qz(b))
    deviation = _signed_angle(intermediate[:, 1], hand_y, hand_x)
    return {'elv_angle': plane, 'shoulder_elv': elevation, 'shoulder_rot': axial,
            'elbow_flexion': elbow, 'pro_sup': pronation, 'flexion': flexion,
            'deviation': deviation}


def _close(a, b, tol=1e-7):
    d = (a - b + 180.0) % 360.0 - 180.0
    return abs(d) < tol


def _random_theta(rng, n):
    lows = np.radians([-180, 5, -180, -60, -180, 5, -180])
    highs = np.radians([180, 175, 180, 85, 180, 175, 180])
    return rng.uniform(lows, highs, size=(n, 7))


@pytest.mark.parametrize('yaw_deg', [0.0, 35.0])
def test_matches_the_geometric_route_on_random_postures(yaw_deg):
    rng = np.random.default_rng(RNG_SEED)
    checked = 0
    for theta in _random_theta(rng, 300):
        angles, flags = _one(theta, thorax_yaw_rad=np.radians(yaw_deg))
        expected = geometric_angles(theta, np.radians(yaw_deg))
        if abs(abs(expected['flexion']) - 90) < 2 or expected['shoulder_elv'] < 2:
            continue
        checked += 1
        for name in clinical.ANGLES:
            assert _close(angles[name], expected[name], 1e-6), (name, angles, expected)
    assert checked > 250


def test_round_trip_through_the_rotations():
    rng = np.random.default_rng(RNG_SEED + 1)
    theta = _random_theta(rng, 200)
    for side in clinical.SIDES:
        for row in theta:
            qs, qe, qw = _posture_quats(row[None, :])
            angles, _ = clinical.clinical_angles(qs, qe, qw, side=side)
            # The arm's own relative rotations (a left arm's unmirrored) from the angles.
            want = clinical.segment_matrices(Q.normalise(qs), qe, qw, side='right')
            got = clinical.rotations_from_angles(angles, side=side)
            for w, g in zip(want, got):
                assert np.allclose(w, g, atol=1e-12)


def _posture_from_axes(humerus_distal, forearm_distal=None):
    """theta1..7 for the humerus along humerus_distal (base frame), the elbow flexed so the
    forearm points along forearm_distal (perpendicular to the humerus) or straight."""
    d = np.asarray(humerus_distal, dtype=float)
    d /= np.linalg.norm(d)
    z = -d
    if forearm_distal is None:
        x = np.cross([0.0, 0.0, 1.0], z) if abs(z[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
        x = np.cross(z, np.cross(x, z))
        theta4 = np.pi / 2
    else:
        x = np.asarray(forearm_distal, dtype=float)
        theta4 = 0.0
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    qs = clinical.quat_from_matrix(np.column_stack([x, y, z])[None])[0]
    l123, _ = kinematics.zxz_from_quat(qs)
    l567, _ = kinematics.zxz_from_quat(np.array([1.0, 0.0, 0.0, 0.0]))
    return np.concatenate([l123, [theta4], l567])


RIGHT, LEFT, FORWARD, BACK, UP, DOWN = ([0, -1, 0], [0, 1, 0], [1, 0, 0], [-1, 0, 0],
                                        [0, 0, 1], [0, 0, -1])


def _angles_q(qw, theta4=0.0):
    """Clinical angles with the arm hanging (slightly abducted), the elbow at theta4 and the
    hand at qw in the forearm."""
    qs = kinematics.zxz_to_quat(np.array([0.0, 0.3, 0.0]))
    angles, _ = clinical.clinical_angles(qs[None], Q.qy(theta4)[None], np.asarray(qw)[None])
    return {k: float(v[0]) for k, v in angles.items()}


def test_known_poses_right_arm():
    # Abducted 90 deg in the frontal plane.
    a, _ = _one(_posture_from_axes(RIGHT))
    assert _close(a['elv_angle'], 0.0) and _close(a['shoulder_elv'], 90.0)
    # Forward flexion 90 deg.
    a, _ = _one(_posture_from_axes(FORWARD))
    assert _close(a['elv_angle'], 90.0) and _close(a['shoulder_elv'], 90.0)
    # Extension 30 deg (behind the body, sagittal plane).
    a, _ = _one(_posture_from_axes(np.array(BACK) * np.sin(np.radians(30))
                                   + np.array(DOWN) * np.cos(np.radians(30))))
    assert _close(a['elv_angle'], -90.0) and _close(a['shoulder_elv'], 30.0)
    # Arm overhead through abduction: elevation 180 (gimbal, flagged).
    a, flags = _one(_posture_from_axes(np.array(UP) + 1e-9 * np.array(RIGHT)))
    assert _close(a['shoulder_elv'], 180.0, 1e-5)
    assert flags & clinical.FLAG_GIMBAL_SHOULDER
    # Elbow at 90 deg with the arm at the side, forearm forward, palm up (supinated).
    a, flags = _one(np.zeros(7))
    for name, value in (('elv_angle', None), ('shoulder_elv', 0.0), ('elbow_flexion', 90.0),
                        ('pro_sup', 0.0), ('flexion', 0.0), ('deviation', 0.0)):
        if value is not None:
            assert _close(a[name], value), (name, a[name])
    assert flags & clinical.FLAG_GIMBAL_SHOULDER      # hanging: only plane + axial defined
    assert _close(a['elv_angle'] + a['shoulder_rot'], 0.0)
    # Full extension.
    a, _ = _one(np.array([0, 0.5, 0, np.pi / 2, 0, 0.5, 0]))
    assert _close(a['elbow_flexion'], 0.0)
    # Arm at the side, elbow at 90, forearm swung medially across the belly: internal 90.
    theta = _posture_from_axes(DOWN, forearm_distal=LEFT)
    a, _ = _one(theta)
    assert _close(a['elv_angle'] + a['shoulder_rot'], 90.0)
    # Forearm pronated 90 deg from palm up (elbow at 90): thumb up, the palm facing medially
    # (+y); for a right arm that is a turn about the forearm's own x by -90 deg.
    hand = _angles_q(Q.qx(np.radians(-90)))
    assert _close(hand['pro_sup'], 90.0) and _close(hand['flexion'], 0.0)
    assert _close(hand['deviation'], 0.0)
    palm = Q.rotate(Q.qx(np.radians(-90)), [0.0, 0.0, 1.0])
    assert np.allclose(palm, LEFT, atol=1e-12)
    # Wrist flexed 30 deg (palmar flexion): with the palm up, the hand tips up, a turn about
    # the forearm frame's y by -30 deg.
    hand = _angles_q(Q.qy(np.radians(-30)))
    assert _close(hand['flexion'], 30.0) and _close(hand['deviation'], 0.0)
    assert _close(hand['pro_sup'], 0.0)
    # Ulnar deviation 20 deg: the hand tips towards the little finger, medially (+y), about
    # the forearm frame's z.
    hand = _angles_q(Q.qz(np.radians(20)))
    assert _close(hand['deviation'], 20.0) and _close(hand['flexion'], 0.0)
    tip = Q.rotate(Q.qz(np.radians(20)), [1.0, 0.0, 0.0])
    assert tip[1] > 0


def test_left_arm_is_the_mirror_image():
    rng = np.random.default_rng(RNG_SEED + 2)
    theta = _random_theta(rng, 50)
    for row in theta:
        qs, qe, qw = _posture_quats(row[None, :])
        right, _ = clinical.clinical_angles(qs, qe, qw, side='right')
        # Reflect the whole arm through the base's x-z plane: a rotation about a becomes one
        # about -S a, i.e. (q0, -q1, q2, -q3); the estimator's frames are reflected alike.
        mirror = np.array([1.0, -1.0, 1.0, -1.0])
        left, _ = clinical.clinical_angles(qs * mirror, qe * mirror, qw * mirror, side='left')
        for name in clinical.ANGLES:
            assert _close(right[name][0], left[name][0], 1e-7), name
    # Known pose: a left arm abducted points to the patient's left (+y).
    a, _ = _one(_posture_from_axes(LEFT), side='left')
    assert _close(a['elv_angle'], 0.0) and _close(a['shoulder_elv'], 90.0)
    a, _ = _one(_posture_from_axes(FORWARD), side='left')
    assert _close(a['elv_angle'], 90.0) and _close(a['shoulder_elv'], 90.0)


def test_thorax_yaw_turns_with_the_patient():
    rng = np.random.default_rng(RNG_SEED + 3)
    yaw = np.radians(40.0)
    for row in _random_theta(rng, 50):
        qs, qe, qw = _posture_quats(row[None, :])
        still, _ = clinical.clinical_angles(qs, qe, qw)
        turned, _ = clinical.clinical_angles(Q.multiply(Q.qz(yaw), qs), qe, qw,
                                             thorax_yaw_rad=yaw)
        for name in clinical.ANGLES:
            assert _close(still[name][0], turned[name][0], 1e-7), name


def test_continuous_through_the_shoulder_gimbal():
    """Swinging the straight arm forward and back through hanging: continuous angles, the
    samples near hanging flagged."""
    t = np.linspace(0.1, 1.9, 1801)
    swing = np.radians(40.0) * np.sin(np.pi * t)          # forward then back
    theta = np.zeros((len(t), 7))
    # The plane of the swing is sagittal: theta1 = -90 deg elevates towards +x.
    theta[:, 0] = -np.pi / 2
    theta[:, 1] = swing
    theta[:, 3] = np.pi / 2
    qs, qe, qw = _posture_quats(theta)
    angles, flags = clinical.clinical_angles(qs, qe, qw)
    for name in clinical.ANGLES:
        assert np.max(np.abs(np.diff(angles[name]))) < 0.5, name
    near = np.abs(np.degrees(swing)) < clinical.GIMBAL_DEG * 0.99
    assert np.all(flags[near] & clinical.FLAG_GIMBAL_SHOULDER)
    assert not np.any(flags[~near & (np.abs(np.degrees(swing)) > 1.5)]
                      & clinical.FLAG_GIMBAL_SHOULDER)
    # Forward flexion then extension in the sagittal plane: on one branch the elevation
    # changes sign while the plane stays at 90 deg.
    assert np.allclose(np.abs(angles['shoulder_elv']), np.abs(np.degrees(swing)), atol=1e-6)
    assert np.allclose((angles['elv_angle'] + 180) % 360 - 180, 90.0, atol=1e-6)


def test_command_line_and_summary(tmp_path, armpose_sim):
    from armpose import simulate
    columns = simulate.simulate('fast', 2.0, 3)
    session = tmp_path / 's.csv'
    session_io.write_session(session, columns, columns.comments)
    posture = tmp_path / 'p.csv'
    subprocess.run([str(armpose_sim), '--input', str(session), '--output', str(posture),
                    '--quiet'], check=True)
    out = tmp_path / 'c.csv'
    env = dict(os.environ, PYTHONPATH=os.path.join(REPO, 'scripts'))
    run = subprocess.run([os.path.join(REPO, '.venv', 'bin', 'python'), '-m', 'armpose.clinical',
                          str(posture), '--output', str(out), '--side', 'left',
                          '--summary-json', str(tmp_path / 'summary.json')],
                         capture_output=True, text=True, env=env, check=True)
    assert 'clinical summary' in run.stdout and 'elbow_flexion' in run.stdout
    table = session_io.read_session(out, required=['t', 'flags'])
    assert list(table) == ['t'] + [f'{n}_deg' for n in clinical.ANGLES] + ['flags']
    assert any('side=left' in c for c in table.comments)
    p = session_io.read_posture(posture)
    assert np.allclose(table['elbow_flexion_deg'], 90.0 - np.degrees(p['theta4']), atol=1e-5)
    # Against the truth: the elbow's clinical angle from the simulator's theta4.
    assert np.sqrt(np.mean((table['elbow_flexion_deg'][500:]
                            - (90 - np.degrees(columns['true_theta4'][500:]))) ** 2)) < 0.2
    result = clinical.summary(table)
    assert result['angles']['elbow_flexion']['range_deg'] > 5
    assert result['angles']['elbow_flexion']['peak_speed_dps'] > 10
    assert set(result['flags_s']) >= {'gyro-only', 'out of reach', 'input rejected'}
    import json
    assert json.loads((tmp_path / 'summary.json').read_text())['side'] == 'left'
