"""What the monitor publishes to Foxglove: an MCAP file and/or the SDK's live WebSocket
server, both from the same decoded CAN messages (foxglove-sdk; one Context per recorder).

Channels (log time = the frame's receive time; in a candump log, the log's own time):
- /tf (foxglove.FrameTransforms, one message per posture sample): base -> shoulder
  (translation to the shoulder centre), shoulder -> thorax (the patient's ISB axes, for
  reference), shoulder -> upper_arm (Q_s), upper_arm -> forearm (elbow at (0, 0, -l_u),
  Q_e = qy(theta4)), forearm -> hand (wrist centre at (l_f, 0, 0), Q_w). The hand frame's
  origin is the estimated wrist, its axes the estimated handle frame.
- /arm (foxglove.SceneUpdate): the segments shoulder-elbow-wrist as a line strip with
  spheres at the joints, in `base`, for the 3D panel.
- /robot/hand_pose (foxglove.PoseInFrame, in `base`): the robot's measured wrist and hand
  orientation, whenever both halves of one pose arrive.
- /posture/joints (JSON): theta1..theta7 (deg), flags, state, counter.
- /posture/clinical (JSON): the seven ISB angles (deg, armpose.clinical) and their flags.
- /posture/wrist_check (JSON): estimated and last measured wrist (m) and their distance (mm).
- /status (JSON): the status cycle's signals (bias, counters, faults).
"""
import json
import math

import numpy as np

import foxglove
from foxglove.channels import FrameTransformsChannel, PoseInFrameChannel, SceneUpdateChannel
from foxglove.messages import (Color, FrameTransform, FrameTransforms, LinePrimitive,
                               LinePrimitiveLineType, Point3, Pose, PoseInFrame, Quaternion,
                               SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3)

from armpose import clinical, kinematics, quat as Q
from armpose.monitor import STATE_NAMES

TOPICS = ('/tf', '/arm', '/robot/hand_pose', '/posture/joints', '/posture/clinical',
          '/posture/wrist_check', '/status')


def _object_schema(properties, title):
    return {'type': 'object', 'title': title,
            'properties': {name: {'type': kind} for name, kind in properties.items()}}


def _json_channel(topic, name, schema, context):
    """A JSON channel whose schema has a name (Foxglove shows it) rather than a hash."""
    return foxglove.Channel(topic, schema=foxglove.Schema(
        name=name, encoding='jsonschema', data=json.dumps(schema).encode()),
        message_encoding='json', context=context)


JOINTS_SCHEMA = _object_schema(dict({f'theta{i}_deg': 'number' for i in range(1, 8)},
                                    flags='integer', state='integer', state_name='string',
                                    counter='integer'), 'armpose robot joint angles')
CLINICAL_SCHEMA = _object_schema(dict({f'{n}_deg': 'number' for n in clinical.ANGLES},
                                      flags='integer', side='string'),
                                 'armpose ISB clinical angles')
STATUS_SCHEMA = {'type': 'object', 'title': 'armpose status cycle (DBC signal names)',
                 'additionalProperties': {'type': 'number'}}
WRIST_SCHEMA = _object_schema({k: 'number' for k in (
    'estimate_x', 'estimate_y', 'estimate_z', 'robot_x', 'robot_y', 'robot_z', 'error_mm')},
    'armpose wrist: estimate against the robot')


def _timestamp(t):
    seconds = math.floor(t)
    nanos = min(int(round((t - seconds) * 1e9)), 999_999_999)
    return Timestamp(sec=int(seconds), nsec=nanos)


def _quaternion(q):
    """foxglove's x, y, z, w from a scalar-first quaternion."""
    return Quaternion(x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0]))


def _vector(v):
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


class Recorder:
    """Publishes decoded samples to an MCAP file (mcap_path) and/or a live server (port)."""

    def __init__(self, geometry, side='right', thorax_yaw_deg=0.0, mcap_path=None,
                 port=None, host='127.0.0.1'):
        self.upper_arm = float(geometry['upper_arm_m'])
        self.forearm = float(geometry['forearm_m'])
        self.shoulder = np.asarray(geometry['shoulder_m'], dtype=float)
        self.side = side
        self.thorax = clinical.quat_from_matrix(
            clinical.thorax_matrix(np.deg2rad(thorax_yaw_deg))[None])[0]
        self.clinical = clinical.Stream(thorax_yaw_deg, side)
        self.context = foxglove.Context()
        self.writer = None
        self.server = None
        if mcap_path is not None:
            self.writer = foxglove.open_mcap(str(mcap_path), allow_overwrite=True,
                                             context=self.context)
        if port is not None:
            self.server = foxglove.start_server(name='armpose', host=host, port=port,
                                                context=self.context)
        c = self.context
        self.tf = FrameTransformsChannel('/tf', context=c)
        self.scene = SceneUpdateChannel('/arm', context=c)
        self.robot = PoseInFrameChannel('/robot/hand_pose', context=c)
        self.joints = _json_channel('/posture/joints', 'armpose.JointAngles', JOINTS_SCHEMA, c)
        self.angles = _json_channel('/posture/clinical', 'armpose.ClinicalAngles',
                                    CLINICAL_SCHEMA, c)
        self.wrist_check = _json_channel('/posture/wrist_check', 'armpose.WristCheck',
                                         WRIST_SCHEMA, c)
        self.status_channel = _json_channel('/status', 'armpose.Status', STATUS_SCHEMA, c)
        self.last_robot_wrist = None
        self.messages = 0

    @property
    def port(self):
        return None if self.server is None else self.server.port

    def _log(self, channel, message, t):
        # A bus's clock can be anything; MCAP log times are unsigned.
        channel.log(message, log_time=max(0, int(round(t * 1e9))))
        self.messages += 1

    def transforms(self, sample):
        """(parent, child, translation, scalar-first rotation) of a posture sample."""
        theta = np.deg2rad([sample[f'theta{i}'] for i in range(1, 8)])
        qs = Q.normalise(np.asarray(sample['Q_s'], dtype=float))
        qw = Q.normalise(np.asarray(sample['Q_w'], dtype=float))
        qe = kinematics.elbow_quat(theta[3])
        identity = np.array([1.0, 0.0, 0.0, 0.0])
        return [('base', 'shoulder', self.shoulder, identity),
                ('shoulder', 'thorax', np.zeros(3), self.thorax),
                ('shoulder', 'upper_arm', np.zeros(3), qs),
                ('upper_arm', 'forearm', np.array([0.0, 0.0, -self.upper_arm]), qe),
                ('forearm', 'hand', np.array([self.forearm, 0.0, 0.0]), qw)], qs, qe, qw, theta

    def posture(self, sample, t):
        chain, qs, qe, qw, theta = self.transforms(sample)
        stamp = _timestamp(t)
        self._log(self.tf, FrameTransforms(transforms=[
            FrameTransform(timestamp=stamp, parent_frame_id=parent, child_frame_id=child,
                           translation=_vector(translation), rotation=_quaternion(rotation))
            for parent, child, translation, rotation in chain]), t)
        elbow = self.shoulder + Q.rotate(qs, [0.0, 0.0, -self.upper_arm])
        wrist = self.shoulder + Q.rotate(qs, kinematics.wrist_in_upper_arm(
            theta[3], self.upper_arm, self.forearm))
        self._log(self.scene, self._scene(stamp, [self.shoulder, elbow, wrist]), t)
        self._log(self.joints, dict(
            {f'theta{i}_deg': float(sample[f'theta{i}']) for i in range(1, 8)},
            flags=int(sample['flags']), state=int(sample['state']),
            state_name=STATE_NAMES.get(sample['state'], str(sample['state'])),
            counter=int(sample['counter'])), t)
        angles, flags = self.clinical.update(qs, qe, qw)
        self._log(self.angles, dict({f'{n}_deg': v for n, v in angles.items()},
                                    flags=flags, side=self.side), t)
        check = {'estimate_x': wrist[0], 'estimate_y': wrist[1], 'estimate_z': wrist[2]}
        if self.last_robot_wrist is not None:
            r = self.last_robot_wrist
            check.update(robot_x=r[0], robot_y=r[1], robot_z=r[2],
                         error_mm=1e3 * float(np.linalg.norm(wrist - r)))
        self._log(self.wrist_check, {k: float(v) for k, v in check.items()}, t)

    def _scene(self, stamp, points):
        bone = Color(r=0.85, g=0.75, b=0.6, a=1.0)
        joint = Color(r=0.2, g=0.45, b=0.8, a=1.0)
        origin = Pose(position=Vector3(x=0.0, y=0.0, z=0.0),
                      orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))
        spheres = [SpherePrimitive(pose=Pose(position=_vector(p), orientation=Quaternion(
            x=0.0, y=0.0, z=0.0, w=1.0)), size=Vector3(x=0.04, y=0.04, z=0.04), color=joint)
            for p in points]
        line = LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=origin, thickness=0.025,
                             scale_invariant=False,
                             points=[Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                                     for p in points], color=bone)
        return SceneUpdate(entities=[SceneEntity(timestamp=stamp, frame_id='base', id='arm',
                                                 frame_locked=False, lines=[line],
                                                 spheres=spheres)])

    def robot_pose(self, wrist, q, t):
        self.last_robot_wrist = np.asarray(wrist, dtype=float)
        self._log(self.robot, PoseInFrame(timestamp=_timestamp(t), frame_id='base',
                                          pose=Pose(position=_vector(wrist),
                                                    orientation=_quaternion(q))), t)

    def status(self, cycle, t):
        message = {k: (int(v) if float(v).is_integer() and 'Bias' not in k else float(v))
                   for k, v in cycle.items() if k not in ('t',)}
        self._log(self.status_channel, message, t)

    def close(self):
        if self.writer is not None:
            self.writer.close()
            self.writer = None
        if self.server is not None:
            self.server.stop()
            self.server = None


def read_mcap(path):
    """{topic: [(log_time_s, decoded message)]} of an MCAP file: protobuf messages through
    mcap-protobuf-support, JSON ones as dicts."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    out, decoders, factory = {}, {}, DecoderFactory()
    with open(path, 'rb') as handle:
        reader = make_reader(handle)
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding == 'json':
                decoded = json.loads(message.data)
            else:
                decoded = decoders.setdefault(channel.id, factory.decoder_for(
                    channel.message_encoding, schema))(message.data)
            out.setdefault(channel.topic, []).append((message.log_time * 1e-9, decoded))
    return out


def chain_pose(transforms, child='hand', root='base'):
    """Position and scalar-first rotation of `child` in `root` from a FrameTransforms
    message (decoded protobuf), composed along the parent links."""
    links = {t.child_frame_id: t for t in transforms.transforms}
    position, rotation = np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    frame = child
    while frame != root:
        link = links[frame]
        q = np.array([link.rotation.w, link.rotation.x, link.rotation.y, link.rotation.z])
        v = np.array([link.translation.x, link.translation.y, link.translation.z])
        position = v + Q.rotate(q, position)
        rotation = Q.multiply(q, rotation)
        frame = link.parent_frame_id
    return position, rotation
