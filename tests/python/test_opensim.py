"""armpose.opensim (scripts/armpose/osim.py): the .osim model and .mot motion, read by the
`opensim` package itself. OpenSim's own forward kinematics of the `hand` body, frame by
frame of the motion (every frame of the demo session, 100 Hz of the others), must put the wrist centre within 1 mm of the
robot's measured wrist and the hand within 0.1 deg of the estimator's Q_s Q_e Q_w."""
import json
import os
import subprocess

import numpy as np
import opensim
import pytest

from armpose import clinical, kinematics, osim, quat as Q, session as session_io, simulate

REPO = os.path.normpath(os.path.join(os.path.dirname(__file__), '..', '..'))
WRIST_BOUND_M = 1e-3
HAND_BOUND_DEG = 0.1
RATE_HZ = 100.0


def _simulate(directory, name, armpose_sim, duration, seed, patient=None):
    patient = patient or {}
    columns = simulate.simulate('fast', duration, seed, **patient)
    session = directory / f'{name}_session.csv'
    session_io.write_session(session, columns, columns.comments)
    posture = directory / f'{name}_posture.csv'
    options = []
    if patient:
        options = ['--upper-arm', repr(patient['upper_arm']), '--forearm', repr(patient['forearm']),
                   '--shoulder', ','.join(map(repr, patient['shoulder'])),
                   '--mount', ','.join(map(repr, patient['mount'])),
                   '--accel-a-pos', ','.join(map(repr, patient['accel_a_pos'])),
                   '--accel-b-pos', ','.join(map(repr, patient['accel_b_pos']))]
    subprocess.run([str(armpose_sim), '--input', str(session), '--output', str(posture),
                    '--quiet', *options], check=True)
    geometry = directory / f'{name}_geometry.json'
    geometry.write_text(json.dumps({
        'upper_arm_m': patient.get('upper_arm', simulate.UPPER_ARM_M),
        'forearm_m': patient.get('forearm', simulate.FOREARM_M),
        'shoulder_m': list(patient.get('shoulder', (0.0, 0.0, 0.0)))}))
    return {'session': session, 'posture': posture, 'geometry': geometry,
            'columns': columns}


@pytest.fixture(scope='module')
def sessions(tmp_path_factory, armpose_sim):
    directory = tmp_path_factory.mktemp('opensim')
    return {
        # What `make demo` runs: 20 s of fast reaching, seed 1, the reference patient.
        'demo': _simulate(directory, 'demo', armpose_sim, 20.0, 1),
        # A fast session of another patient: shoulder off the origin, other lengths.
        'patient': _simulate(directory, 'patient', armpose_sim, 5.0, 7, simulate.patient(5)),
        'dir': directory,
    }


def _vec(v):
    return np.array([v.get(i) for i in range(3)])


def _mat(r):
    return np.array([[r.get(i, j) for j in range(3)] for i in range(3)])


def opensim_hand_poses(model_path, motion_path):
    """Times, hand origins (N, 3) and hand rotations (N, 3, 3) by OpenSim's own kinematics of
    the model along the motion."""
    model = opensim.Model(str(model_path))
    state = model.initSystem()
    table = opensim.TimeSeriesTable(str(motion_path))
    labels = list(table.getColumnLabels())
    assert labels == list(osim.COORDINATES)
    assert table.getTableMetaDataAsString('inDegrees') == 'yes'
    coordinates = [model.getCoordinateSet().get(name) for name in labels]
    hand = model.getBodySet().get('hand')
    times = np.array(table.getIndependentColumn())
    positions, rotations = [], []
    for row in range(table.getNumRows()):
        values = table.getRowAtIndex(row)
        for column, coordinate in enumerate(coordinates):
            coordinate.setValue(state, np.deg2rad(values[column]), False)
        model.realizePosition(state)
        positions.append(_vec(hand.getPositionInGround(state)))
        rotations.append(_mat(hand.getTransformInGround(state).R()))
    return times, np.array(positions), np.array(rotations)


def round_trip(work, tmp_path, side='right', thorax_yaw_deg=0.0, rate_hz=RATE_HZ):
    model_path = tmp_path / f'arm_{side}.osim'
    motion_path = tmp_path / f'arm_{side}.mot'
    geometry, _, rows = osim.export(work['posture'], model_path, motion_path,
                                    calibration=work['geometry'], side=side,
                                    thorax_yaw_deg=thorax_yaw_deg, rate_hz=rate_hz)
    times, positions, rotations = opensim_hand_poses(model_path, motion_path)
    assert len(times) == rows
    posture = session_io.read_posture(work['posture'])
    index = np.searchsorted(posture['t'], times - 1e-9)
    assert np.allclose(posture['t'][index], times, atol=1e-9)
    qs, qe, qw = (Q.normalise(np.stack([posture[f'{k}{i}'] for i in range(4)], -1)[index])
                  for k in ('qs', 'qe', 'qw'))
    theta4 = posture['theta4'][index]
    shoulder = np.asarray(geometry['shoulder_m'])
    estimated = shoulder + Q.rotate(qs, kinematics.wrist_in_upper_arm(
        theta4, geometry['upper_arm_m'], geometry['forearm_m']))
    columns = work['columns']
    measured = np.stack([columns[f'wrist_{a}'] for a in 'xyz'], -1)[index]
    hand = Q.multiply(Q.multiply(qs, qe), qw)
    hand_error = np.rad2deg(Q.angle_between(clinical.quat_from_matrix(rotations), hand))
    return {'wrist_vs_measured_m': np.linalg.norm(positions - measured, axis=-1),
            'wrist_vs_estimate_m': np.linalg.norm(positions - estimated, axis=-1),
            'hand_deg': hand_error, 'frames': len(times)}


# The demo's every frame (OpenSim takes ~3 s for 20001), the other session at 100 Hz.
@pytest.mark.parametrize('name, rate_hz', [('demo', None), ('patient', RATE_HZ)])
def test_opensim_reproduces_the_wrist_and_hand(sessions, tmp_path, name, rate_hz):
    errors = round_trip(sessions[name], tmp_path, rate_hz=rate_hz)
    print(f"{name}: {errors['frames']} frames, OpenSim hand origin vs robot wrist max "
          f"{1e3 * errors['wrist_vs_measured_m'].max():.3f} mm, vs estimate max "
          f"{1e3 * errors['wrist_vs_estimate_m'].max():.2e} mm, hand orientation max "
          f"{errors['hand_deg'].max():.2e} deg")
    assert errors['wrist_vs_measured_m'].max() < WRIST_BOUND_M
    # The model is the estimator's kinematics: only the file's 9 digits separate them.
    assert errors['wrist_vs_estimate_m'].max() < 1e-6
    assert errors['hand_deg'].max() < HAND_BOUND_DEG
    assert errors['hand_deg'].max() < 1e-4


@pytest.mark.parametrize('side, yaw', [('left', 0.0), ('right', 30.0), ('left', -20.0)])
def test_opensim_round_trip_mirrored_and_turned(sessions, tmp_path, side, yaw):
    errors = round_trip(sessions['patient'], tmp_path, side, yaw)
    assert errors['wrist_vs_measured_m'].max() < WRIST_BOUND_M
    assert errors['wrist_vs_estimate_m'].max() < 1e-6
    assert errors['hand_deg'].max() < 1e-4


def _pose(model, state, values):
    for name in osim.COORDINATES:
        model.getCoordinateSet().get(name).setValue(state, np.deg2rad(values.get(name, 0.0)),
                                                    False)
    model.realizePosition(state)
    body = {name: model.getBodySet().get(name) for name in ('humerus', 'forearm', 'hand')}
    return {name: _vec(b.getPositionInGround(state)) for name, b in body.items()}


@pytest.mark.parametrize('side', ['right', 'left'])
def test_model_names_and_known_poses(tmp_path, side):
    geometry = {'upper_arm_m': 0.31, 'forearm_m': 0.26, 'shoulder_m': [0.05, -0.02, 0.03]}
    path = tmp_path / 'arm.osim'
    osim.write_model(path, geometry, side=side)
    model = opensim.Model(str(path))
    state = model.initSystem()
    coordinates = [model.getCoordinateSet().get(i).getName()
                   for i in range(model.getCoordinateSet().getSize())]
    assert sorted(coordinates) == sorted(['elv_angle', 'shoulder_elv', 'shoulder_rot',
                                          'elbow_flexion', 'pro_sup', 'deviation', 'flexion'])
    bodies = [model.getBodySet().get(i).getName() for i in range(model.getBodySet().getSize())]
    assert {'humerus', 'forearm', 'hand'} <= set(bodies)
    shoulder = np.array(geometry['shoulder_m'])
    lu, lf = geometry['upper_arm_m'], geometry['forearm_m']
    lateral = np.array([0.0, -1.0, 0.0]) if side == 'right' else np.array([0.0, 1.0, 0.0])
    anterior, up = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    # Anatomical position: everything hangs below the shoulder.
    p = _pose(model, state, {})
    assert np.allclose(p['humerus'], shoulder, atol=1e-12)
    assert np.allclose(p['hand'], shoulder - (lu + lf) * up, atol=1e-12)
    # Abduction 90 deg in the frontal plane: the arm points laterally.
    p = _pose(model, state, {'elv_angle': 0, 'shoulder_elv': 90})
    assert np.allclose(p['hand'], shoulder + (lu + lf) * lateral, atol=1e-12)
    # Forward flexion 90 deg: the arm points forward.
    p = _pose(model, state, {'elv_angle': 90, 'shoulder_elv': 90})
    assert np.allclose(p['hand'], shoulder + (lu + lf) * anterior, atol=1e-12)
    # Elbow at 90 deg with the arm at the side: the forearm points forward.
    p = _pose(model, state, {'elbow_flexion': 90})
    assert np.allclose(p['forearm'], shoulder - lu * up, atol=1e-12)
    assert np.allclose(p['hand'], shoulder - lu * up + lf * anterior, atol=1e-12)
    # Internal rotation 90 deg with the elbow at 90: the forearm swings medially.
    p = _pose(model, state, {'elbow_flexion': 90, 'shoulder_rot': 90})
    assert np.allclose(p['hand'], shoulder - lu * up - lf * lateral, atol=1e-12)


def test_motion_file_format(sessions, tmp_path):
    motion = tmp_path / 'm.mot'
    osim.export(sessions['patient']['posture'], None, motion, rate_hz=RATE_HZ)
    lines = motion.read_text().splitlines()
    end = lines.index('endheader')
    header = dict(line.split('=', 1) for line in lines[1:end] if '=' in line)
    assert header['inDegrees'] == 'yes'
    assert lines[end + 1].split('\t') == ['time', *osim.COORDINATES]
    assert int(header['nRows']) == len(lines) - end - 2
    assert int(header['nColumns']) == 8
    t = np.array([float(line.split('\t')[0]) for line in lines[end + 2:]])
    assert np.allclose(np.diff(t), 1.0 / RATE_HZ)


def test_command_line(sessions, tmp_path):
    env = dict(os.environ, PYTHONPATH=os.path.join(REPO, 'scripts'))
    work = sessions['patient']
    run = subprocess.run([os.path.join(REPO, '.venv', 'bin', 'python'), '-m', 'armpose.opensim',
                          '--posture', str(work['posture']), '--calibration', str(work['geometry']),
                          '--model', str(tmp_path / 'a.osim'), '--motion', str(tmp_path / 'a.mot'),
                          '--rate', '100', '--side', 'left'],
                         capture_output=True, text=True, env=env, check=True)
    assert 'left arm' in run.stdout and (tmp_path / 'a.osim').exists()
    model = opensim.Model(str(tmp_path / 'a.osim'))
    model.initSystem()
