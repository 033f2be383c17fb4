"""An OpenSim model of a patient's 7-DOF arm and a session's motion for it.

    python -m armpose.opensim --posture POSTURE.csv [--calibration CAL.json]
                              --model ARM.osim --motion MOTION.mot [--rate HZ]
                              [--side right|left] [--thorax-yaw DEG]

The model (OpenSim 4 XML, written here without OpenSim itself) has ground = the robot base
frame and three bodies: `humerus` (origin at the shoulder centre, axes those of the
estimator's upper-arm frame), `forearm` (origin at the elbow, x towards the wrist, turned
by pro_sup about its long axis) and `hand` (origin at the wrist centre, axes the robot
handle's). Its coordinates carry the MoBL-ARMS names: elv_angle, shoulder_elv, shoulder_rot
(shoulder, Y-X-Y), elbow_flexion, pro_sup (elbow), flexion, deviation (wrist), with the
signs of armpose.clinical, whose angles the motion file holds, so OpenSim's forward
kinematics of `hand` is the estimator's hand pose (docs/clinical.md).

The motion is an OpenSim storage file (.mot): a header ending in `endheader`, then time and
the seven coordinates in degrees, tab separated.
"""
import argparse
import json
import sys
import time

import numpy as np

from armpose import clinical, session as session_io

# The reference board's geometry (simulate.UPPER_ARM_M, FOREARM_M), shoulder at the origin.
DEFAULT_GEOMETRY = {'upper_arm_m': 0.30, 'forearm_m': 0.27, 'shoulder_m': [0.0, 0.0, 0.0]}
# Segment inertial properties only so that OpenSim accepts the bodies (de Leva 1996, 70 kg):
# the model is for kinematics, its dynamics are not meant to be used.
MASS_KG = {'humerus': 1.9, 'forearm': 1.1, 'hand': 0.4}
COM_FRACTION = {'humerus': 0.58, 'forearm': 0.46, 'hand': 0.5}
HAND_LENGTH_M = 0.08

# (coordinate, right-arm axis in the joint frame, range in degrees) per joint; ISB axes.
# OpenSim refuses a joint with two rotations about one axis, so the shoulder's Y-X-Y is three
# joints in a row through two massless bodies (as MoBL-ARMS does), each with two unused axes.
JOINTS = {
    'shoulder0': [('elv_angle', (0, 1, 0), (-180, 180)),
                  (None, (1, 0, 0), None), (None, (0, 0, 1), None)],
    'shoulder1': [('shoulder_elv', (-1, 0, 0), (-30, 180)),
                  (None, (0, 1, 0), None), (None, (0, 0, 1), None)],
    'shoulder2': [('shoulder_rot', (0, 1, 0), (-120, 120)),
                  (None, (1, 0, 0), None), (None, (0, 0, 1), None)],
    'elbow': [('elbow_flexion', (0, 0, 1), (-10, 160)),
              ('pro_sup', (0, 1, 0), (-120, 120)),
              (None, (1, 0, 0), None)],
    'wrist': [('flexion', (0, 0, 1), (-90, 90)),
              ('deviation', (1, 0, 0), (-45, 45)),
              (None, (0, 1, 0), None)],
}
PHANTOMS = ('humerus_plane', 'humerus_elevation')
COORDINATES = tuple(name for axes in JOINTS.values() for name, _, _ in axes if name)


def load_geometry(calibration=None, **overrides):
    """upper_arm_m, forearm_m, shoulder_m from a calibration JSON (or the defaults), with
    any non-None override on top."""
    geometry = dict(DEFAULT_GEOMETRY)
    if calibration:
        with open(calibration, encoding='utf-8') as handle:
            data = json.load(handle)
        for key in DEFAULT_GEOMETRY:
            if key in data:
                geometry[key] = data[key]
    for key, value in overrides.items():
        if value is not None:
            geometry[key] = value
    geometry['shoulder_m'] = [float(v) for v in geometry['shoulder_m']]
    geometry['upper_arm_m'] = float(geometry['upper_arm_m'])
    geometry['forearm_m'] = float(geometry['forearm_m'])
    return geometry


def body_fixed_xyz(matrix):
    """OpenSim's `orientation` (frame-fixed x-y-z angles, rad) of a rotation matrix."""
    m = np.asarray(matrix, dtype=float)
    b = np.arcsin(np.clip(m[0, 2], -1.0, 1.0))
    a = np.arctan2(-m[1, 2], m[2, 2])
    c = np.arctan2(-m[0, 1], m[0, 0])
    return a, b, c


def _vec(values):
    return ' '.join(repr(float(v)) for v in values)


def _offset_frame(name, parent, translation, rotation):
    return (f'<PhysicalOffsetFrame name="{name}">'
            f'<socket_parent>{parent}</socket_parent>'
            f'<translation>{_vec(translation)}</translation>'
            f'<orientation>{_vec(body_fixed_xyz(rotation))}</orientation>'
            '</PhysicalOffsetFrame>')


def joint_axes(joint, side):
    """The joint's (coordinate, axis, range) with a left arm's axes mirrored: the
    reflection S through the sagittal plane turns a rotation about a into one about -S a."""
    mirror = np.diag([1.0, 1.0, -1.0])
    out = []
    for name, axis, limits in JOINTS[joint]:
        axis = np.asarray(axis, dtype=float)
        if side == 'left':
            axis = -mirror @ axis
        out.append((name, axis + 0.0, limits))
    return out


def _custom_joint(name, parent_frame, child_frame, axes):
    coordinates = []
    transforms = []
    for index, (coordinate, axis, limits) in enumerate(axes, start=1):
        if coordinate:
            low, high = np.deg2rad(limits)
            coordinates.append(
                f'<Coordinate name="{coordinate}"><default_value>0</default_value>'
                f'<default_speed_value>0</default_speed_value>'
                f'<range>{_vec([low, high])}</range><clamped>false</clamped>'
                f'<locked>false</locked></Coordinate>')
            function = '<LinearFunction name="function"><coefficients>1 0</coefficients></LinearFunction>'
            names = coordinate
        else:
            function = '<Constant name="function"><value>0</value></Constant>'
            names = ''
        transforms.append(f'<TransformAxis name="rotation{index}"><coordinates>{names}'
                          f'</coordinates><axis>{_vec(axis)}</axis>{function}</TransformAxis>')
    for index, axis in enumerate(np.eye(3), start=1):
        transforms.append(f'<TransformAxis name="translation{index}"><coordinates></coordinates>'
                          f'<axis>{_vec(axis)}</axis>'
                          '<Constant name="function"><value>0</value></Constant></TransformAxis>')
    return (f'<CustomJoint name="{name}">'
            f'<socket_parent_frame>{parent_frame[0]}</socket_parent_frame>'
            f'<socket_child_frame>{child_frame[0]}</socket_child_frame>'
            f'<coordinates>{"".join(coordinates)}</coordinates>'
            f'<frames>{parent_frame[1]}{child_frame[1]}</frames>'
            f'<SpatialTransform>{"".join(transforms)}</SpatialTransform>'
            '</CustomJoint>')


def _body(name, mass, com, length, radius):
    """A body with a nominal inertia and an ellipsoid along -Y_isb for the GUI."""
    com = np.asarray(com, dtype=float)
    i_long = 0.5 * mass * radius ** 2
    i_cross = mass * (3 * radius ** 2 + length ** 2) / 12.0
    inertia = [i_cross, i_cross, i_cross, 0, 0, 0]
    # The long axis: humerus z, forearm and hand x.
    axis = 2 if name == 'humerus' else 0
    inertia[axis] = i_long
    radii = [radius, radius, radius]
    radii[axis] = 0.5 * length
    return (f'<Body name="{name}">'
            '<attached_geometry>'
            f'<Ellipsoid name="{name}_shape"><socket_frame>{name}_centre</socket_frame>'
            f'<Appearance><color>0.85 0.75 0.6</color></Appearance>'
            f'<radii>{_vec(radii)}</radii></Ellipsoid>'
            '</attached_geometry>'
            f'<mass>{mass!r}</mass><mass_center>{_vec(com)}</mass_center>'
            f'<inertia>{_vec(inertia)}</inertia>'
            '</Body>'), _offset_frame(f'{name}_centre', f'/bodyset/{name}', com, np.eye(3))


def model_xml(geometry, side='right', thorax_yaw_deg=0.0, name='armpose_arm'):
    """The .osim document of the arm for `geometry` (load_geometry's dict)."""
    if side not in clinical.SIDES:
        raise ValueError(f'side must be one of {clinical.SIDES}')
    upper, fore = geometry['upper_arm_m'], geometry['forearm_m']
    shoulder = np.asarray(geometry['shoulder_m'], dtype=float)
    thorax = clinical.thorax_matrix(np.deg2rad(thorax_yaw_deg))
    bodies = [f'<Body name="{phantom}"><mass>0</mass><mass_center>0 0 0</mass_center>'
              '<inertia>0 0 0 0 0 0</inertia></Body>' for phantom in PHANTOMS]
    shapes = []
    for body, com, length, radius in (
            ('humerus', [0, 0, -COM_FRACTION['humerus'] * upper], upper, 0.045),
            ('forearm', [COM_FRACTION['forearm'] * fore, 0, 0], fore, 0.035),
            ('hand', [COM_FRACTION['hand'] * HAND_LENGTH_M, 0, 0], HAND_LENGTH_M, 0.03)):
        xml, shape = _body(body, MASS_KG[body], com, length, radius)
        bodies.append(xml)
        shapes.append(shape)
    joints = [
        _custom_joint('shoulder0',
                      ('thorax_offset', _offset_frame('thorax_offset', '/ground', shoulder, thorax)),
                      ('/bodyset/humerus_plane', ''), joint_axes('shoulder0', side)),
        _custom_joint('shoulder1', ('/bodyset/humerus_plane', ''),
                      ('/bodyset/humerus_elevation', ''), joint_axes('shoulder1', side)),
        _custom_joint('shoulder2', ('/bodyset/humerus_elevation', ''),
                      ('humerus_offset', _offset_frame('humerus_offset', '/bodyset/humerus',
                                                       [0, 0, 0], clinical.C_UPPER)),
                      joint_axes('shoulder2', side)),
        _custom_joint('elbow',
                      ('humerus_offset', _offset_frame('humerus_offset', '/bodyset/humerus',
                                                       [0, 0, -upper], clinical.C_UPPER)),
                      ('forearm_offset', _offset_frame('forearm_offset', '/bodyset/forearm',
                                                       [0, 0, 0], clinical.C_FOREARM)),
                      joint_axes('elbow', side)),
        _custom_joint('wrist',
                      ('forearm_offset', _offset_frame('forearm_offset', '/bodyset/forearm',
                                                       [fore, 0, 0], clinical.C_FOREARM)),
                      ('hand_offset', _offset_frame('hand_offset', '/bodyset/hand',
                                                    [0, 0, 0], clinical.C_FOREARM)),
                      joint_axes('wrist', side)),
    ]
    marker = ('<Marker name="wrist_centre"><socket_parent_frame>/bodyset/hand'
              '</socket_parent_frame><location>0 0 0</location><fixed>true</fixed></Marker>')
    credits = (f'armpose: {side} arm, upper arm {upper:.4f} m, forearm {fore:.4f} m, '
               f'shoulder {_vec(shoulder)} m in the robot base frame, thorax yaw '
               f'{thorax_yaw_deg:g} deg; coordinates as armpose.clinical')
    return ('<?xml version="1.0" encoding="UTF-8" ?>\n'
            '<OpenSimDocument Version="40000">\n'
            f'<Model name="{name}">'
            f'<credits>{credits}</credits>'
            '<gravity>0 0 -9.8066499999999994</gravity>'
            '<length_units>meters</length_units><force_units>N</force_units>'
            '<Ground name="ground"/>'
            f'<BodySet name="bodyset"><objects>{"".join(bodies)}</objects></BodySet>'
            f'<JointSet name="jointset"><objects>{"".join(joints)}</objects></JointSet>'
            f'<MarkerSet name="markerset"><objects>{marker}</objects></MarkerSet>'
            f'<components>{"".join(shapes)}</components>'
            '</Model>\n</OpenSimDocument>\n')


def write_model(path, geometry, side='right', thorax_yaw_deg=0.0):
    with open(path, 'w', encoding='utf-8', newline='\n') as handle:
        handle.write(model_xml(geometry, side, thorax_yaw_deg))


def subsample(columns, rate_hz):
    """Every k-th row so that the rate is about rate_hz (None: all rows)."""
    t = np.asarray(columns['t'], dtype=float)
    if rate_hz is None or len(t) < 2:
        return columns
    step = max(1, int(round(1.0 / (rate_hz * np.median(np.diff(t))))))
    return {name: np.asarray(values)[::step] for name, values in columns.items()}


def write_motion(path, clinical_columns, name='armpose'):
    """The clinical angles as an OpenSim storage (.mot) file, degrees."""
    t = np.asarray(clinical_columns['t'], dtype=float)
    table = np.column_stack([t] + [np.asarray(clinical_columns[f'{c}_deg'], dtype=float)
                                   for c in COORDINATES])
    # OpenSim reads a missing angle as nan and its forward kinematics would fail on it:
    # hold the last good value instead (the posture is flagged there anyway).
    for column in range(1, table.shape[1]):
        values = table[:, column]
        bad = ~np.isfinite(values)
        if np.all(bad):
            values[:] = 0.0
        elif np.any(bad):
            index = np.where(~bad, np.arange(len(values)), 0)
            np.maximum.accumulate(index, out=index)
            first = int(np.argmax(~bad))
            values[:] = values[index]
            values[:first] = values[first]
    lines = [name, 'version=1', f'nRows={table.shape[0]}', f'nColumns={table.shape[1]}',
             'inDegrees=yes', 'endheader', '\t'.join(('time',) + COORDINATES)]
    lines += ['\t'.join('%.9g' % v for v in row) for row in table]
    with open(path, 'w', encoding='utf-8', newline='\n') as handle:
        handle.write('\n'.join(lines) + '\n')


def export(posture_path, model_path, motion_path, calibration=None, side=None,
           thorax_yaw_deg=None, rate_hz=None, geometry_overrides=None):
    """Model and motion for a posture file; returns (geometry, settings, rows written)."""
    geometry = load_geometry(calibration, **(geometry_overrides or {}))
    settings = clinical.patient_settings(side, thorax_yaw_deg, calibration)
    columns = clinical.from_posture(session_io.read_posture(posture_path),
                                    settings['thorax_yaw_deg'], settings['side'])
    columns = subsample(columns, rate_hz)
    if model_path:
        write_model(model_path, geometry, settings['side'], settings['thorax_yaw_deg'])
    if motion_path:
        write_motion(motion_path, columns)
    return geometry, settings, len(columns['t'])


def _triple(text):
    values = [float(v) for v in text.split(',')]
    if len(values) != 3:
        raise argparse.ArgumentTypeError('expected X,Y,Z')
    return values


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m armpose.opensim',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--posture', help='posture CSV (armpose-sim --output)')
    parser.add_argument('--calibration', help="the patient's calibration JSON")
    parser.add_argument('--model', help='.osim file to write')
    parser.add_argument('--motion', help='.mot file to write (needs --posture)')
    parser.add_argument('--rate', type=float, help='motion rate in Hz (default: every row)')
    parser.add_argument('--upper-arm', type=float, help='m (overrides the calibration)')
    parser.add_argument('--forearm', type=float, help='m (overrides the calibration)')
    parser.add_argument('--shoulder', type=_triple, help='X,Y,Z m (overrides the calibration)')
    clinical.add_patient_arguments(parser)
    args = parser.parse_args(argv)
    if not args.model and not args.motion:
        parser.error('nothing to write: give --model and/or --motion')
    if args.motion and not args.posture:
        parser.error('--motion needs --posture')
    started = time.perf_counter()
    overrides = {'upper_arm_m': args.upper_arm, 'forearm_m': args.forearm,
                 'shoulder_m': args.shoulder}
    if args.posture:
        geometry, settings, rows = export(args.posture, args.model, args.motion,
                                          args.calibration, args.side, args.thorax_yaw,
                                          args.rate, overrides)
    else:
        geometry = load_geometry(args.calibration, **overrides)
        settings = clinical.patient_settings(args.side, args.thorax_yaw, args.calibration)
        write_model(args.model, geometry, settings['side'], settings['thorax_yaw_deg'])
        rows = 0
    elapsed = time.perf_counter() - started
    if args.model:
        print(f"model: {args.model} ({settings['side']} arm, upper arm "
              f"{geometry['upper_arm_m']:.4f} m, forearm {geometry['forearm_m']:.4f} m)")
    if args.motion:
        print(f'motion: {args.motion} ({rows} frames)')
    print(f'exported in {elapsed:.2f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
