"""The twin against the C estimator on a real patient's mounting: points off the humeral axis
(the lever-arm compensation and its reweighting of the fit), a shoulder away from the robot's
origin, a turned board, and a slip of the band (the model-mismatch flag)."""
import os
import pathlib
import subprocess

import numpy as np
import pytest

from armpose import quat as Q
from armpose import session, simulate, twin

ROOT = pathlib.Path(__file__).resolve().parents[2]
PATIENT = simulate.patient(1)

# Both estimators start at the first sample and settle after exactly 1 s, a whole number of
# the simulator's 1 ms samples: the handover to TRACKING then hangs on the last bit of a time
# the C code sums in float32 and the twin in float64. A board clock 50 ppm fast (within a
# crystal's tolerance) moves it 50 us off that tie, where both sums agree.
CLOCK_SCALE = 1.0 + 50e-6

# The largest attitude difference, measured at 2.65e-5 rad on the correct session: the float32
# filter's rounding against float64. After the slip the band stays turned and the model
# mismatched: the fit and the gyros pull apart, and the float32 filter's compromise between
# them drifts from the twin's, by up to 4.95e-4 rad in the slip's first second (on the same
# session with the points moved onto the axis, where the twin's code is unchanged, 3.1e-4
# rad). Three times each; leaving out the lever's reweighting of the fit alone costs 5e-4 rad
# on the correct session, the compensation's tangential term 2.7e-3 rad.
CORRECT_TOLERANCE_RAD = 7.5e-5
SLIP_TOLERANCE_RAD = 1.5e-3
SLIP_TIME_S = 2.0


@pytest.fixture(scope='module')
def sim_binary():
    path = pathlib.Path(os.environ.get('ARMPOSE_SIM', ROOT / 'build/host/armpose-sim'))
    if not path.exists():
        subprocess.run(['make', '-C', str(ROOT), str(path.relative_to(ROOT))], check=True)
    return path


def _numbers(values):
    return ','.join(repr(float(v)) for v in values)


def _as_float32(values):
    return np.asarray(values, dtype=np.float32).astype(float)


def _both(sim_binary, tmp_path, **slip):
    patient = PATIENT
    columns = simulate.simulate('fast', 4.0, 3, **patient, **slip)
    inputs = {name: np.asarray(columns[name], dtype=float) for name in session.SESSION_COLUMNS}
    inputs['t'] = inputs['t'] * CLOCK_SCALE
    path, posture = tmp_path / 'session.csv', tmp_path / 'posture.csv'
    session.write_session(path, inputs)
    subprocess.run([str(sim_binary), '--input', str(path), '--output', str(posture), '--quiet',
                    '--upper-arm', repr(patient['upper_arm']),
                    '--forearm', repr(patient['forearm']),
                    '--shoulder', _numbers(patient['shoulder']),
                    '--mount', _numbers(patient['mount']),
                    '--accel-a-pos', _numbers(patient['accel_a_pos']),
                    '--accel-b-pos', _numbers(patient['accel_b_pos'])], check=True)
    c_out = session.read_posture(posture)
    # What the C code sees: the file's values, and the geometry, as float32.
    written = session.read_session(path)
    seen = {name: written[name] if name == 't' else _as_float32(written[name])
            for name in session.SESSION_COLUMNS}
    cfg = twin.Config(upper_arm_m=float(_as_float32(patient['upper_arm'])),
                      forearm_m=float(_as_float32(patient['forearm'])),
                      shoulder_m=_as_float32(patient['shoulder']),
                      mount=Q.normalise(_as_float32(patient['mount'])),
                      accel_a_m=_as_float32(patient['accel_a_pos']),
                      accel_b_m=_as_float32(patient['accel_b_pos']))
    twin_out = twin.run(seen, cfg)
    assert len(c_out['t']) == len(twin_out['t'])
    return c_out, twin_out


def _attitude_difference(a, b):
    """Per sample, the angle (rad) between the two outputs' Q_s."""
    qa = np.column_stack([a[f'qs{i}'] for i in range(4)])
    qb = np.column_stack([b[f'qs{i}'] for i in range(4)])
    return np.array([2.0 * np.linalg.norm(Q.multiply(Q.conjugate(Q.normalise(p)),
                                                     Q.normalise(q))[1:])
                     for p, q in zip(qa, qb)])


def _assert_flags_equal(c_out, twin_out):
    differ = np.flatnonzero(c_out['flags'] != twin_out['flags'])
    assert differ.size == 0, (
        f'{differ.size} samples differ, first at t = {c_out["t"][differ[0]]:.3f} s: '
        f'C {c_out["flags"][differ[0]]}, twin {twin_out["flags"][differ[0]]}')


def test_twin_matches_c_on_an_off_axis_mounting(sim_binary, tmp_path):
    c_out, twin_out = _both(sim_binary, tmp_path)
    # A lever worth compensating: 1.3 cm.
    lever = twin.two_point_lever(np.array(PATIENT['accel_a_pos']), np.array(PATIENT['accel_b_pos']))
    assert np.linalg.norm(lever) > 0.01
    difference = _attitude_difference(c_out, twin_out)
    print(f'max attitude difference {difference.max():.3g} rad at t = '
          f'{c_out["t"][difference.argmax()]:.3f} s')
    assert difference.max() < CORRECT_TOLERANCE_RAD, difference.max()
    _assert_flags_equal(c_out, twin_out)
    assert not np.any(c_out['flags'] & twin.FLAG_MODEL_MISMATCH)
    assert np.any(c_out['flags'] & twin.FLAG_TRACKING)


def test_twin_matches_c_through_a_slip(sim_binary, tmp_path):
    c_out, twin_out = _both(sim_binary, tmp_path, slip_time=SLIP_TIME_S,
                            slip_rotation=(0.0, 0.0, 8.0))
    difference = _attitude_difference(c_out, twin_out)
    # The samples' own clock runs fast; the slip is at SLIP_TIME_S on the simulator's.
    slipped = c_out['t'] >= SLIP_TIME_S * CLOCK_SCALE
    print(f'max attitude difference {difference[~slipped].max():.3g} rad before the slip, '
          f'{difference[slipped].max():.3g} rad after')
    assert difference[~slipped].max() < CORRECT_TOLERANCE_RAD, difference[~slipped].max()
    assert difference[slipped].max() < SLIP_TOLERANCE_RAD, difference[slipped].max()
    _assert_flags_equal(c_out, twin_out)
    flagged = np.flatnonzero(c_out['flags'] & twin.FLAG_MODEL_MISMATCH)
    # Flagged within a second of the slip, and held: the band does not slip back.
    assert flagged.size > 0 and c_out['t'][flagged[0]] - c_out['t'][slipped][0] < 1.0
    assert np.all(c_out['flags'][flagged[0]:] & twin.FLAG_MODEL_MISMATCH)
