"""The Python CAN tools (scripts/armpose/can_protocol.py, robot_sim.py, monitor.py,
config_tool.py) on python-can's in-process `virtual` interface, one fresh channel per test:
no CAN hardware or kernel support needed.

The fake board here answers configuration requests with the firmware's semantics
(firmware/app/app_loop.c serve_request, firmware/can/config_link.c screen): counter,
operation and parameter echoed, a repeated counter dropped unanswered, the value after the
request in the answer."""
import math
import random
import threading
import time
import uuid

import can
import cantools
import numpy as np
import pytest
from crccheck.crc import Crc8SaeJ1850

from armpose import can_protocol as P
from armpose import config_tool, monitor, robot_sim, session


@pytest.fixture
def channel():
    return f'armpose-test-{uuid.uuid4().hex}'


def virtual_bus(channel, **kwargs):
    return can.Bus(interface='virtual', channel=channel, **kwargs)


def drain(bus):
    frames = []
    while (msg := bus.recv(0)) is not None:
        frames.append(msg)
    return frames


def send(bus, frame_id, data):
    bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))


# --- can_protocol ----------------------------------------------------------------------

def test_crc_check_value():
    assert P.crc8(b'123456789') == 0x4B == Crc8SaeJ1850.calc(b'123456789')
    assert P.crc8(b'') == 0x00


def test_seal_puts_counter_and_crc():
    data = P.seal(0x180, bytes([1, 2, 3, 4, 5, 6, 0xF0]), counter=9)
    assert data[:6] == bytes([1, 2, 3, 4, 5, 6]) and data[6] == 0xF9
    assert data[7] == Crc8SaeJ1850.calc(bytes([0x01, 0x80]) + data[:7])
    assert P.seal(0x180, data) == data      # an 8th byte is replaced
    with pytest.raises(ValueError):
        P.seal(0x180, bytes(6))
    with pytest.raises(ValueError):
        P.seal(0x800, bytes(7))


def example_values(message, rng):
    """Physical values within each signal's range, on the signal's grid."""
    values = {}
    signals = message.signals
    if message.is_multiplexed():
        # One page: the multiplexer picks which signals the frame carries.
        selector = next(s for s in signals if s.is_multiplexer)
        page = rng.randint(0, int(selector.maximum))
        signals = [s for s in signals if not s.multiplexer_ids or page in s.multiplexer_ids]
        values[selector.name] = page
    for signal in signals:
        if signal.name in P.FRAME_SIGNALS or signal.name in values:
            continue
        if signal.is_float:
            values[signal.name] = rng.choice([0.0, 0.25, 1234.5, 60000.0])
            continue
        low = round(signal.scaled_to_raw(signal.minimum))
        high = round(signal.scaled_to_raw(signal.maximum))
        raw = rng.choice([low, high, rng.randint(low, high)])
        values[signal.name] = signal.raw_to_scaled(raw, decode_choices=False)
    return values


def test_encode_decode_round_trip_every_message():
    rng = random.Random(7)
    db = cantools.database.load_file(str(P.DBC), strict=True)
    assert len(P.POSTURE_MESSAGES) == 5 and len(P.STATUS_MESSAGES) == 3
    for message in db.messages:
        for counter in (0, 7, 15):
            values = example_values(message, rng)
            frame_id, data = P.encode(message.name, values, counter)
            assert frame_id == message.frame_id and len(data) == 8
            assert data[6] & 0x0F == counter and data[6] & 0xF0 == 0
            high, low = frame_id >> 8, frame_id & 0xFF
            assert data[7] == Crc8SaeJ1850.calc(bytes([high, low]) + data[:7])
            name, decoded = P.decode(frame_id, data)
            assert name == message.name
            assert decoded['Counter'] == counter and decoded['Crc'] == data[7]
            reference = message.decode(data, decode_choices=False)
            assert set(decoded) == set(reference)
            for signal in (message.get_signal_by_name(n) for n in reference):
                assert decoded[signal.name] == reference[signal.name]
                if signal.name not in P.FRAME_SIGNALS:
                    assert decoded[signal.name] == pytest.approx(values[signal.name],
                                                                 abs=signal.scale / 2)


def test_encode_refuses_bad_signal_sets():
    with pytest.raises(ValueError, match='missing'):
        P.encode('HandPoseWrist', {'WristX': 0.0, 'WristY': 0.0}, 0)
    with pytest.raises(ValueError, match='unknown'):
        P.encode('HandPoseWrist', {'WristX': 0, 'WristY': 0, 'WristZ': 0, 'Wristz': 0}, 0)
    with pytest.raises(ValueError, match='set by encode'):
        P.encode('HandPoseWrist', {'WristX': 0, 'WristY': 0, 'WristZ': 0, 'Counter': 1}, 0)
    with pytest.raises(ValueError, match='counter'):
        P.encode('HandPoseWrist', {'WristX': 0, 'WristY': 0, 'WristZ': 0}, 16)


def test_decode_rejects_bad_crc_dlc_and_id():
    frame_id, data = P.encode('HandPoseWrist', {'WristX': 0.1, 'WristY': -0.2, 'WristZ': 0.3}, 4)
    P.decode(frame_id, data)
    corrupted = bytes([data[0] ^ 0x01]) + data[1:]
    with pytest.raises(P.CrcError, match='Crc'):
        P.decode(frame_id, corrupted)
    with pytest.raises(P.CrcError):
        P.decode(0x101, data)                 # right bytes, other identifier
    with pytest.raises(P.DlcError, match='7 data bytes'):
        P.decode(frame_id, data[:7])
    with pytest.raises(P.DlcError):
        P.decode(frame_id, data + b'\x00')
    with pytest.raises(P.UnknownIdError, match='0x123'):
        P.decode(0x123, data)
    for error in (P.CrcError, P.DlcError, P.UnknownIdError):
        assert issubclass(error, P.ProtocolError) and issubclass(error, ValueError)


def posture_frames(counter, theta, q_s, q_w, flags=0x0002, state=3):
    """The five encoded posture frames of a sample; q_s and q_w with q0 >= 0."""
    frames = [
        P.encode('PostureShoulderQuat',
                 {f'ShoulderQ{i}': q_s[i] for i in (1, 2, 3)}, counter),
        P.encode('PostureWristQuat', {f'WristQ{i}': q_w[i] for i in (1, 2, 3)}, counter),
        P.encode('PostureAngles123', {f'Theta{i}': theta[i - 1] for i in (1, 2, 3)}, counter),
        P.encode('PostureAngles456', {f'Theta{i}': theta[i - 1] for i in (4, 5, 6)}, counter),
        P.encode('PostureAngle7Flags', {'Theta7': theta[6], 'EstimatorFlags': flags,
                                        'AppState': state}, counter),
    ]
    return frames


def unit(q):
    norm = math.sqrt(sum(c * c for c in q))
    return tuple(c / norm for c in q)


Q_S = unit((0.9, 0.1, -0.3, 0.2))
Q_W = unit((0.2, -0.6, 0.1, 0.7))
THETA = (10.0, -20.5, 33.33, 90.0, -179.99, 0.01, 45.0)


def test_posture_assembler_groups_and_drops_incomplete():
    assembler = P.PostureAssembler()
    frames = posture_frames(3, THETA, Q_S, Q_W)
    results = [assembler.feed(*P.decode(i, d), t=0.5) for i, d in frames]
    assert results[:4] == [None] * 4
    sample = results[4]
    assert sample['counter'] == 3 and sample['state'] == 3 and sample['flags'] == 0x0002
    assert sample['t'] == 0.5
    for i in range(7):
        assert sample[f'theta{i + 1}'] == pytest.approx(THETA[i], abs=0.005)
    assert sample['Q_s'] == pytest.approx(Q_S, abs=2e-4) and sample['Q_s'][0] >= 0
    assert sample['Q_w'] == pytest.approx(Q_W, abs=2e-4)
    # Counter 4 loses its last three frames; counter 5 arrives whole.
    for frame_id, data in posture_frames(4, THETA, Q_S, Q_W)[:2]:
        assert assembler.feed(*P.decode(frame_id, data)) is None
    out = [assembler.feed(*P.decode(i, d)) for i, d in posture_frames(5, THETA, Q_S, Q_W)]
    assert [s['counter'] for s in out if s] == [5]
    assert assembler.incomplete == [(4, ('PostureAngles123', 'PostureAngles456',
                                         'PostureAngle7Flags'))]
    # A repeated frame within a group closes it too; flush reports an open group.
    first = posture_frames(6, THETA, Q_S, Q_W)[0]
    assembler.feed(*P.decode(*first))
    assembler.feed(*P.decode(*first))
    assembler.flush()
    assert [c for c, _ in assembler.incomplete] == [4, 6, 6]
    assert assembler.complete == 2
    # Other messages are not its business.
    assert assembler.feed(*P.decode(*P.encode('HandPoseWrist', {
        'WristX': 0, 'WristY': 0, 'WristZ': 0}, 1))) is None


def status_frames(counter, rejected=3):
    return [
        P.encode('StatusBias', {'GyroBiasX': 0.001, 'GyroBiasY': -0.002, 'GyroBiasZ': 0.0},
                 counter),
        P.encode('StatusCounters', {'RejectedCanFrames': rejected, 'RejectedSamples': 0,
                                    'LostAdcFrames': 1, 'IncompletePoses': 2}, counter),
        P.encode('StatusFaults', {'ChannelFaults': 0x0101, 'FrontendStatus': 0x04,
                                  'StalePose': 1, 'PoseFault': 0, 'ConfigSource': 1,
                                  'CanErrorPassive': 0, 'CanBusOffSeen': 0}, counter),
    ]


def test_status_assembler():
    assembler = P.StatusAssembler()
    out = [assembler.feed(*P.decode(i, d), t=1.0) for i, d in status_frames(11)]
    cycle = out[2]
    assert out[:2] == [None, None]
    assert cycle['counter'] == 11 and cycle['RejectedCanFrames'] == 3
    assert cycle['GyroBiasY'] == pytest.approx(-0.002) and cycle['StalePose'] == 1
    assert 'Crc' not in cycle and 'Counter' not in cycle


def test_counter_tracker():
    tracker = P.CounterTracker()
    steps = [tracker.update(0x180, c) for c in (14, 15, 0, 0, 3)]
    assert steps == [None, 1, 1, 0, 3]
    assert tracker.repeated[0x180] == 1 and tracker.jumps[0x180] == 1
    assert tracker.lost[0x180] == 2
    assert tracker.update(0x181, 5) is None      # per identifier
    assert len(tracker.problems()) == 1 and '0x180' in tracker.problems()[0]


# --- robot_sim -------------------------------------------------------------------------

def write_pose_session(path, rows, dt):
    t = [0.25 + k * dt for k in range(rows)]
    columns = {'t': t,
               'wrist_x': [0.3 + 0.001 * k for k in range(rows)],
               'wrist_y': [-0.1] * rows,
               'wrist_z': [0.2 - 0.002 * k for k in range(rows)]}
    # Alternate the quaternion's sign: the robot sends the q0 >= 0 one either way.
    hand = [tuple(c * (-1) ** k * 2.0 for c in unit((0.5, 0.5, -0.5, 0.1 * k / rows)))
            for k in range(rows)]
    columns.update({f'hand_q{i}': [q[i] for q in hand] for i in range(4)})
    session.write_session(path, {k: np.asarray(v, dtype=float) for k, v in columns.items()},
                          comments=['robot_sim test'])
    return columns, [unit(q) for q in hand]


def test_robot_sim_plays_session(tmp_path, channel, capsys):
    rows, dt = 40, 0.005
    path = tmp_path / 'session.csv'
    columns, hand = write_pose_session(path, rows, dt)
    with virtual_bus(channel) as receiver:
        before = time.time()     # the virtual bus stamps frames with time.time()
        status = robot_sim.main(['--session', str(path), '--interface', 'virtual',
                                 '--channel', channel])
        frames = drain(receiver)
    assert status == 0
    assert f'{rows} poses, {2 * rows} frames sent' in capsys.readouterr().out
    assert len(frames) == 2 * rows
    for k in range(rows):
        wrist_msg, orientation_msg = frames[2 * k], frames[2 * k + 1]
        name_w, wrist = P.decode_message(wrist_msg)
        name_o, orientation = P.decode_message(orientation_msg)
        assert (name_w, name_o) == ('HandPoseWrist', 'HandPoseOrientation')
        assert wrist['Counter'] == orientation['Counter'] == k % 16
        for axis in 'XYZ':
            assert wrist[f'Wrist{axis}'] == pytest.approx(columns[f'wrist_{axis.lower()}'][k],
                                                          abs=2.5e-5)
        q = P.unit_quaternion(*(orientation[f'HandQ{i}'] for i in (1, 2, 3)))
        sign = 1.0 if hand[k][0] >= 0 else -1.0
        assert q == pytest.approx([sign * c for c in hand[k]], abs=2e-4)
    # Timing: generous bounds (the content above is exact). Row k is due k dt after the
    # playback started, which is after `before`: never earlier, and not much later.
    for k in range(rows):
        assert frames[2 * k].timestamp - before >= k * dt - 0.002
    assert frames[-1].timestamp - before <= (rows - 1) * dt + 0.5


def test_robot_sim_rate_scale_and_skipped_rows(tmp_path, channel):
    rows = 10
    path = tmp_path / 'session.csv'
    columns, _ = write_pose_session(path, rows, 0.01)
    text = path.read_text().splitlines()
    # Row 3 without a pose (the robot had none): skipped, the counter does not advance.
    fields = text[2 + 3].split(',')
    fields[1] = 'nan'
    text[2 + 3] = ','.join(fields)
    path.write_text('\n'.join(text) + '\n')
    t, poses = robot_sim.load_poses(path)
    assert np.all(np.isnan(poses[3])) and np.sum(np.isnan(poses[:, 0])) == 1
    with virtual_bus(channel) as receiver:
        with virtual_bus(channel) as sender:
            summary = robot_sim.play(sender, t, poses, rate_scale=4.0)
        received = drain(receiver)
    assert summary.poses == rows - 1 and summary.skipped == 1 and summary.frames == 18
    assert [P.counter_of(m.data) for m in received[::2]] == list(range(rows - 1))
    assert summary.elapsed_s < (rows * 0.01) / 4.0 + 0.2


def test_robot_sim_refuses_unsendable_pose(tmp_path):
    path = tmp_path / 'session.csv'
    write_pose_session(path, 3, 0.01)
    text = path.read_text().replace('\n0.26,0.301,', '\n0.26,1.7,')
    path.write_text(text)
    with pytest.raises(ValueError, match=r'session.csv:4: cannot send this pose: wrist'):
        robot_sim.load_poses(path)


class FakeClock:
    """time.monotonic/time.sleep stand-ins: every sleep overshoots by 0.4 ms."""

    def __init__(self):
        self.now = 100.0

    def clock(self):
        return self.now

    def sleep(self, seconds):
        self.now += seconds + 0.0004


class RecordingBus:
    def __init__(self, clock, stop_after=None):
        self.clock = clock
        self.stop_after = stop_after
        self.times = []
        self.counters = []

    def send(self, msg):
        if len(self.times) == self.stop_after:
            raise KeyboardInterrupt
        self.times.append(self.clock.now)
        self.counters.append(P.counter_of(msg.data))


def test_robot_sim_deadlines_do_not_drift():
    clock = FakeClock()
    bus = RecordingBus(clock)
    t = [k * 0.001 for k in range(500)]
    poses = np.zeros((len(t), 6))
    summary = robot_sim.play(bus, t, poses, late_s=0.001, clock=clock.clock,
                             sleep=clock.sleep)
    # Each row 0.4 ms after its absolute deadline, never 500 x 0.4 ms.
    for k in range(1, len(t)):
        assert bus.times[2 * k] - 100.0 == pytest.approx(t[k] + 0.0004, abs=1e-9)
    assert summary.late == 0 and summary.max_lateness_s == pytest.approx(0.0004)
    looped = robot_sim.play(RecordingBus(clock), t, poses, late_s=0.0001,
                            clock=clock.clock, sleep=clock.sleep)
    assert looped.late == len(t) - 1       # the first row has no sleep before it


def test_robot_sim_loop_runs_on():
    clock = FakeClock()
    t = [0.0, 0.01, 0.02]                   # a pass is 30 ms: one period after the last row
    bus = RecordingBus(clock, stop_after=2 * 7)
    summary = robot_sim.play(bus, t, np.zeros((3, 6)), rate_scale=2.0, loop=True,
                             clock=clock.clock, sleep=clock.sleep)
    assert summary.interrupted and summary.poses == 7 and summary.loops == 2
    assert bus.counters[::2] == list(range(7))            # the counter runs on
    due = [(p * 0.03 + o) / 2.0 for p in range(3) for o in t][:7]
    assert [s - bus.times[0] for s in bus.times[::2]] == pytest.approx(due, abs=1e-3)


# --- monitor ---------------------------------------------------------------------------

def test_monitor_records_posture_samples(tmp_path, channel, capsys):
    out = tmp_path / 'posture.csv'
    with virtual_bus(channel) as mon_bus, virtual_bus(channel) as sender:
        for counter in (0, 1, 2):
            theta = [v + counter for v in THETA[:4]] + list(THETA[4:])
            for frame_id, data in posture_frames(counter, theta, Q_S, Q_W, flags=counter):
                send(sender, frame_id, data)
            if counter == 1:
                for frame_id, data in status_frames(counter):
                    send(sender, frame_id, data)
        for frame_id, data in posture_frames(3, THETA, Q_S, Q_W)[:3]:     # incomplete
            send(sender, frame_id, data)
        frame_id, data = posture_frames(5, THETA, Q_S, Q_W, state=4)[0]
        send(sender, frame_id, data[:7] + bytes([data[7] ^ 0xFF]))        # bad Crc
        send(sender, 0x123, bytes(8))                                       # unknown
        for frame_id, data in posture_frames(5, THETA, Q_S, Q_W, state=4):  # gap 3 -> 5
            send(sender, frame_id, data)
        status = monitor.main(['--interface', 'virtual', '--channel', channel,
                               '--csv', str(out), '--duration', '0.2'], bus=mon_bus)
    assert status == 0
    text = capsys.readouterr().out
    posture = session.read_session(out, required=monitor.CSV_COLUMNS)
    assert list(posture) == monitor.CSV_COLUMNS
    assert posture.comments[0].startswith('armpose.monitor: t0_epoch=')
    assert list(posture['counter']) == [0, 1, 2, 5]
    assert list(posture['flags']) == [0, 1, 2, 2]
    assert list(posture['state']) == [3, 3, 3, 4]
    assert posture['theta1'][2] == pytest.approx(THETA[0] + 2, abs=0.005)
    assert posture['theta5'][0] == pytest.approx(THETA[4], abs=0.005)
    for i in range(4):
        assert posture[f'qs{i}'][1] == pytest.approx(Q_S[i], abs=2e-4)
        assert posture[f'qw{i}'][3] == pytest.approx(Q_W[i], abs=2e-4)
    assert all(b >= a for a, b in zip(posture['t_rx'], posture['t_rx'][1:]))
    # The report: one bad Crc, an unknown identifier, the jumps and the incomplete sample.
    assert 'crc errors: 1, length errors: 0' in text
    assert 'unknown identifiers: 0x123: 1' in text
    assert '0x183 PostureAngles456: 0 repeated, 1 jumps (2 frames missing)' in text
    assert 'incomplete posture groups: 1' in text and 'counter 3: missing' in text
    assert 'status  # 1' in text and 'StalePose' in text
    assert 'Tracking' in text and 'Fault' in text


def test_monitor_limits_posture_lines():
    lines = []

    class Out:
        def write(self, text):
            lines.extend(t for t in text.split('\n') if t)

    mon = monitor.Monitor(out=Out(), max_lines_per_s=10.0, t0=0.0)
    for k in range(100):                 # 1 s of samples at 100 Hz
        for frame_id, data in posture_frames(k % 16, THETA, Q_S, Q_W):
            mon.handle(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False,
                                   timestamp=1.0 + 0.01 * k))
    assert mon.samples == 100
    assert 9 <= len(lines) <= 11


# --- config_tool -----------------------------------------------------------------------

DEFAULTS = {1: 0.30, 2: 0.27, 3: 0.10, 4: 0.24, 5: 100.0, 6: 10.0, 7: 20.0, 8: 500.0,
            **{n: 0.0 for n in range(9, 21)}, 17: -0.10, 20: -0.24}
OK, UNKNOWN_PARAMETER, OUT_OF_RANGE, BUSY, STORAGE_ERROR, BAD_REQUEST = range(6)


class FakeBoard(threading.Thread):
    """Answers ConfigRequests like the firmware; drops a repeated counter unanswered."""

    def __init__(self, channel, last_counter=None, save_result=OK):
        super().__init__(daemon=True)
        self.bus = virtual_bus(channel)
        self.settings = dict(DEFAULTS)
        self.last_counter = last_counter
        self.save_result = save_result
        self.requests = []
        self.answered = []
        self.stopping = threading.Event()

    def run(self):
        while not self.stopping.is_set():
            msg = self.bus.recv(0.01)
            if msg is None or msg.arbitration_id != 0x080:
                continue
            try:
                _, request = P.decode_message(msg)
            except P.ProtocolError:
                continue
            self.requests.append(request)
            if request['Counter'] == self.last_counter:
                continue
            self.last_counter = request['Counter']
            result, value = self.serve(request)
            frame_id, data = P.encode('ConfigResponse', {
                'Operation': request['Operation'], 'Result': result,
                'ParameterId': request['ParameterId'], 'Value': value}, request['Counter'],
                strict=False)
            self.answered.append(request)
            send(self.bus, frame_id, data)

    def valid(self, parameter, value):
        if parameter >= 9:                      # positions and the mount: signed
            return -60000 <= value <= 60000
        if parameter >= 5 and value != round(value):
            return False
        if parameter in (5, 6):
            return value > 0 and 1000 % int(value) == 0
        return 0 < value <= 60000

    def serve(self, request):
        op, parameter, value = request['Operation'], request['ParameterId'], request['Value']
        if op > 4:
            return BAD_REQUEST, value
        if op in (0, 1) and parameter not in self.settings:
            return UNKNOWN_PARAMETER, value
        if op == 0:
            return OK, self.settings[parameter]
        if op == 1:
            if not (-60000 <= value <= 60000) or not self.valid(parameter, value):
                return OUT_OF_RANGE, self.settings[parameter]
            self.settings[parameter] = value
            return OK, value
        if op == 2:
            return self.save_result, value
        if op == 4:
            self.settings = dict(DEFAULTS)
        return OK, value

    def stop(self):
        self.stopping.set()
        self.join(1.0)
        self.bus.shutdown()


@pytest.fixture
def board(channel):
    fake = FakeBoard(channel)
    fake.start()
    yield fake
    fake.stop()


def tool(channel, *command):
    return config_tool.main(['--interface', 'virtual', '--channel', channel,
                             '--timeout', '0.3', *command])


def test_config_set_get_round_trip(board, channel, capsys):
    assert tool(channel, 'set', 'upper-arm', '0.32') == 0
    assert board.settings[1] == pytest.approx(0.32, rel=1e-6)
    assert 'upper-arm (UpperArmLength) = 0.32 m' in capsys.readouterr().out
    assert tool(channel, 'get', 'upper-arm') == 0
    assert 'upper-arm (UpperArmLength) = 0.32 m' in capsys.readouterr().out
    assert tool(channel, 'set', '5', '200') == 0
    assert tool(channel, 'get', 'posture-rate') == 0
    assert 'posture-rate (PostureRate) = 200 Hz' in capsys.readouterr().out
    request = board.answered[-1]
    assert (request['Operation'], request['ParameterId'], request['Value']) == (0, 5, 0.0)


def test_config_error_results(board, channel, capsys):
    assert tool(channel, 'get', '21') == 1
    assert 'get parameter 21: UnknownParameter' in capsys.readouterr().err
    assert tool(channel, 'set', 'posture-rate', '7') == 1
    err = capsys.readouterr().err
    assert 'OutOfRange' in err and 'it stays 100 Hz' in err
    assert tool(channel, 'set', 'pose-fault-ms', '-1') == 1      # the board decides
    assert 'OutOfRange' in capsys.readouterr().err
    board.save_result = BUSY
    assert tool(channel, 'save') == 1
    assert 'error: save: Busy' in capsys.readouterr().err


def test_config_operations_and_dump(board, channel, capsys):
    board.settings[2] = 0.31
    assert tool(channel, 'save') == 0
    assert tool(channel, 'reset-filter') == 0
    assert tool(channel, 'restore-defaults') == 0
    assert board.settings == DEFAULTS
    # (Each run starts at a random counter: one equal to the previous run's last is
    # dropped by the board and sent again, so look at the answered requests.)
    assert [r['Operation'] for r in board.answered] == [2, 3, 4]
    assert all(r['ParameterId'] == 0 and r['Value'] == 0 for r in board.requests)
    assert tool(channel, 'dump') == 0
    out = capsys.readouterr().out
    assert 'save: Ok' in out and 'reset-filter: Ok' in out and 'restore-defaults: Ok' in out
    lines = [line for line in out.splitlines() if ' = ' in line]
    assert [line.split()[0] for line in lines] == [name for name, _, _ in
                                                   config_tool.PARAMETERS]
    assert 'pose-fault-ms (PoseFault) = 500 ms' in out
    counters = [r['Counter'] for r in board.answered[3:]]
    assert [r['ParameterId'] for r in board.answered[3:]] == list(range(1, 21))
    assert all((b - a) % 16 == 1 for a, b in zip(counters, counters[1:]))


def test_config_repeated_counter_is_resent(channel, capsys):
    # The board took counter 5 last (another run of the tool): the first request is
    # dropped as a duplicate, the resend with counter 6 is answered.
    board = FakeBoard(channel, last_counter=5)
    board.start()
    try:
        assert tool(channel, '--counter', '5', 'get', 'forearm') == 0
    finally:
        board.stop()
    assert [r['Counter'] for r in board.requests] == [5, 6]
    assert [r['Counter'] for r in board.answered] == [6]
    assert 'forearm (ForearmLength) = 0.27 m' in capsys.readouterr().out


def test_config_timeout(channel, capsys):
    status = config_tool.main(['--interface', 'virtual', '--channel', channel,
                               '--timeout', '0.1', '--retries', '1', 'get', 'forearm'])
    assert status == config_tool.EXIT_NO_ANSWER == 3
    err = capsys.readouterr().err
    assert 'no ConfigResponse within 0.1 s (2 attempt(s))' in err


def test_config_command_line(channel):
    with pytest.raises(SystemExit) as exit_info:
        config_tool.main(['--interface', 'virtual', '--channel', channel, 'get', 'elbow'])
    assert exit_info.value.code == 2
    assert config_tool.parameter_number('0x05') == 5
    # The command-line names are the DBC's ParameterId table, in order.
    assert {n: config_tool.PARAMETER_NAMES[n] for _, n, _ in config_tool.PARAMETERS} == {
        1: 'UpperArmLength', 2: 'ForearmLength', 3: 'AccelADistance', 4: 'AccelBDistance',
        5: 'PostureRate', 6: 'StatusRate', 7: 'PoseTimeout', 8: 'PoseFault', 9: 'ShoulderX',
        10: 'ShoulderY', 11: 'ShoulderZ', 12: 'MountQ1', 13: 'MountQ2', 14: 'MountQ3',
        15: 'AccelAX', 16: 'AccelAY', 17: 'AccelAZ', 18: 'AccelBX', 19: 'AccelBY',
        20: 'AccelBZ'}
    assert config_tool.parameter_number('shoulder-y') == 10
    assert config_tool.parameter_number('mount-q3') == 14
    assert config_tool.RESULT_NAMES[1] == 'UnknownParameter'
