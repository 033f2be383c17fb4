"""The monitor's Foxglove outputs (armpose.recording): --mcap read back with the `mcap`
reader, whose frame transforms must put the hand within 1 mm of the robot's measured wrist
in every message; and --foxglove, the SDK's live WebSocket server on localhost, to which a
plain WebSocket client subscribes and receives every advertised channel."""
import base64
import json
import os
import subprocess
import threading
import time

import can
import numpy as np
import pytest
from websockets.sync import client as websockets_client

from armpose import candump, clinical, monitor, quat as Q, recording, session as session_io
from armpose import simulate

REPO = os.path.normpath(os.path.join(os.path.dirname(__file__), '..', '..'))
PYTHON = os.path.join(REPO, '.venv', 'bin', 'python')
ENV = dict(os.environ, PYTHONPATH=os.path.join(REPO, 'scripts'))
WRIST_BOUND_M = 1e-3


def _board_logs(directory, armpose_sim, duration, seed, patient=None, name='s'):
    """Session -> the robot's log -> the board loop on it (armpose-sim's log mode)."""
    columns = simulate.simulate('fast', duration, seed, **(patient or {}))
    session = directory / f'{name}.csv'
    session_io.write_session(session, columns, columns.comments)
    robot = directory / f'{name}_robot.log'
    board = directory / f'{name}_board.log'
    subprocess.run([PYTHON, '-m', 'armpose.candump', 'robot-log', '--session', str(session),
                    '--output', str(robot)], check=True, env=ENV, capture_output=True)
    options = []
    if patient:
        options = ['--upper-arm', repr(patient['upper_arm']), '--forearm',
                   repr(patient['forearm'])]
    subprocess.run([str(armpose_sim), '--adc-replay', str(session), '--can-in', str(robot),
                    '--can-out', str(board), *options], check=True, capture_output=True)
    return {'session': session, 'robot': robot, 'board': board, 'columns': columns}


@pytest.fixture(scope='module')
def demo(tmp_path_factory, armpose_sim):
    """What `make demo` records: the 20 s fast session of seed 1 through the board loop."""
    directory = tmp_path_factory.mktemp('mcap')
    logs = _board_logs(directory, armpose_sim, 20.0, 1, name='demo')
    mcap = directory / 'demo.mcap'
    run = subprocess.run([PYTHON, '-m', 'armpose.monitor', '--log', str(logs['robot']),
                          '--log', str(logs['board']), '--mcap', str(mcap), '--quiet',
                          '--side', 'left'], check=True, env=ENV, capture_output=True, text=True)
    assert 'recorded to' in run.stdout
    logs['mcap'] = mcap
    return logs


def test_mcap_transform_chain_reproduces_the_wrist(demo):
    messages = recording.read_mcap(demo['mcap'])
    assert set(recording.TOPICS) <= set(messages)
    robot_t = np.array([t for t, _ in messages['/robot/hand_pose']])
    robot = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z]
                      for _, m in messages['/robot/hand_pose']])
    assert len(robot_t) == len(demo['columns']['t'])
    # The robot's poses are the session's wrist to the frame's 0.05 mm.
    session_wrist = np.stack([demo['columns'][f'wrist_{a}'] for a in 'xyz'], -1)
    assert np.max(np.abs(robot - session_wrist)) <= 2.5e-5 + 1e-9
    errors = []
    for t, transforms in messages['/tf']:
        frames = {tf.child_frame_id: tf.parent_frame_id for tf in transforms.transforms}
        assert frames == {'shoulder': 'base', 'thorax': 'shoulder', 'upper_arm': 'shoulder',
                          'forearm': 'upper_arm', 'hand': 'forearm'}
        position, _ = recording.chain_pose(transforms)
        # The pose the board used: the last one received at or before the posture's frames.
        index = np.searchsorted(robot_t, t + 1e-9) - 1
        errors.append(np.linalg.norm(position - robot[index]))
    errors = np.array(errors)
    print(f'MCAP: {len(errors)} transform messages, hand vs robot wrist max '
          f'{1e3 * errors.max():.3f} mm, RMS {1e3 * np.sqrt(np.mean(errors ** 2)):.3f} mm')
    assert len(errors) == 2001
    assert errors.max() < WRIST_BOUND_M


def test_mcap_angles_and_status(demo):
    messages = recording.read_mcap(demo['mcap'])
    joints = messages['/posture/joints']
    samples = candump.decode_posture(candump.read_log(demo['board']))[0]
    assert len(joints) == len(samples)
    for (_, message), sample in zip(joints, samples):
        assert message['theta4_deg'] == pytest.approx(np.degrees(sample['theta4']), abs=1e-9)
        assert message['flags'] == sample['flags']
    clinical_messages = [m for _, m in messages['/posture/clinical']]
    assert all(m['side'] == 'left' for m in clinical_messages)
    # Streamed one sample at a time, the angles equal the whole-file computation.
    qs = np.array([[s[f'qs{k}'] for k in range(4)] for s in samples])
    qw = np.array([[s[f'qw{k}'] for k in range(4)] for s in samples])
    qe = Q.qy(np.array([s['theta4'] for s in samples]))
    batch, _ = clinical.clinical_angles(qs, qe, qw, side='left')
    for name in clinical.ANGLES:
        streamed = np.array([m[f'{name}_deg'] for m in clinical_messages])
        assert np.allclose(streamed, batch[name], atol=1e-9), name
    status = messages['/status']
    assert len(status) == 201
    assert {'GyroBiasX', 'RejectedSamples', 'ChannelFaults', 'counter'} <= set(status[-1][1])
    check = [m for _, m in messages['/posture/wrist_check'] if 'error_mm' in m]
    assert check and max(m['error_mm'] for m in check) < 1.0


def _decoder(channel):
    """A protobuf decoder for an advertised channel (schema: base64 FileDescriptorSet)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel['schema']))
    pool = descriptor_pool.DescriptorPool()
    for proto in files.file:
        pool.Add(proto)
    return message_factory.GetMessageClass(
        pool.FindMessageTypeByName(channel['schemaName'])).FromString


def test_live_foxglove_server(tmp_path, armpose_sim):
    logs = _board_logs(tmp_path, armpose_sim, 1.0, 3, name='live')
    frames = sorted([(f.time_us, 0, f) for f in candump.read_log(logs['robot'])]
                    + [(f.time_us, 1, f) for f in candump.read_log(logs['board'])],
                    key=lambda item: item[:2])
    channel = f'armpose-live-{os.getpid()}'
    sender = can.Bus(interface='virtual', channel=channel)
    receiver = can.Bus(interface='virtual', channel=channel)
    ready = threading.Event()
    recorder = {}

    def started(publisher):
        recorder['port'] = publisher.port
        ready.set()

    result = {}

    def run_monitor():
        result['status'] = monitor.main(['--interface', 'virtual', '--channel', channel,
                                         '--foxglove', '--port', '0', '--duration', '4',
                                         '--quiet'], bus=receiver, on_publisher=started)

    thread = threading.Thread(target=run_monitor, daemon=True)
    thread.start()
    try:
        assert ready.wait(10), 'the server did not start'
        url = f"ws://127.0.0.1:{recorder['port']}"
        with websockets_client.connect(url, subprotocols=['foxglove.sdk.v1'],
                                       open_timeout=5) as ws:
            info = json.loads(ws.recv(timeout=5))
            assert info['op'] == 'serverInfo'
            advertised = {}
            deadline = time.monotonic() + 5
            while set(recording.TOPICS) - set(advertised) and time.monotonic() < deadline:
                message = json.loads(ws.recv(timeout=5))
                if message['op'] == 'advertise':
                    advertised.update({c['topic']: c for c in message['channels']})
            assert set(recording.TOPICS) <= set(advertised)
            ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                {'id': index, 'channelId': c['id']}
                for index, c in enumerate(advertised.values(), start=1)]}))
            by_subscription = {index: c for index, c in enumerate(advertised.values(), start=1)}
            time.sleep(0.3)
            for _, _, frame in frames:
                sender.send(can.Message(arbitration_id=frame.can_id, data=frame.data,
                                        is_extended_id=False))
            received = {}
            deadline = time.monotonic() + 5
            while time.monotonic() < deadline:
                try:
                    message = ws.recv(timeout=1)
                except TimeoutError:
                    break
                if isinstance(message, bytes) and message[0] == 0x01:
                    subscription = int.from_bytes(message[1:5], 'little')
                    topic = by_subscription[subscription]['topic']
                    received.setdefault(topic, []).append(message[13:])
                counts = {topic: len(payloads) for topic, payloads in received.items()}
                if (counts.get('/posture/joints', 0) >= 101 and counts.get('/status', 0) >= 11
                        and counts.get('/robot/hand_pose', 0) >= 1001):
                    break
    finally:
        thread.join(10)
        sender.shutdown()
        receiver.shutdown()
    assert result.get('status') == 0
    assert set(recording.TOPICS) <= set(received), set(recording.TOPICS) - set(received)
    assert len(received['/tf']) == 101
    joints = [json.loads(p) for p in received['/posture/joints']]
    samples = candump.decode_posture(candump.read_log(logs['board']))[0]
    assert [j['counter'] for j in joints] == [s['counter'] for s in samples]
    # The live transforms: the same chain, the same wrist.
    decode = _decoder(advertised['/tf'])
    robot = [_decoder(advertised['/robot/hand_pose'])(p) for p in received['/robot/hand_pose']]
    assert len(robot) == 1001
    last = decode(received['/tf'][-1])
    position, _ = recording.chain_pose(last)
    wrist = np.array([robot[-1].pose.position.x, robot[-1].pose.position.y,
                      robot[-1].pose.position.z])
    assert np.linalg.norm(position - wrist) < WRIST_BOUND_M
