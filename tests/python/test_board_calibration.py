"""The board's own calibration end to end, in board mode on the host: armpose-sim
--adc-replay on a simulated minute of a patient (simulate.patient(1), the slow scenario),
with a CAN log that starts the calibration, lets the board collect, solve and report, and
accepts the result; the accepted result survives a restart (--storage DIR). Also a poor
result (the collection finished early), a rejection, the parameters read back over CAN,
the calibration file config_tool writes from the board's frames read by armpose-sim
--calibration in board mode, and config_tool's calibrate and apply against a simulated board
on python-can's virtual bus. Runs the sanitized build (env ARMPOSE_SIM overrides the path)."""
import json
import math
import os
import subprocess
import threading
import time

import can
import pytest

from armpose import can_protocol as P, candump, config_tool, session as session_io, simulate

REPO = os.path.normpath(os.path.join(os.path.dirname(__file__), '..', '..'))
SIM = os.path.abspath(os.environ.get('ARMPOSE_SIM')
                      or os.path.join(REPO, 'build', 'host-san', 'armpose-sim'))

START_US = 200_500            # between rows: the request arrives before row 201's frame
COLLECT_S = 55.0
ACCEPT_US = 58_000_500


@pytest.fixture(scope='module', autouse=True)
def binary():
    if not os.access(SIM, os.X_OK):
        pytest.fail(f'{SIM} not built: run `make {os.path.relpath(SIM, REPO)}` '
                    '(or set ARMPOSE_SIM)')


def truth(comments):
    """The simulation's true geometry from its '# truth:' line."""
    line = next(c for c in comments if c.startswith('truth:'))
    values = {}
    for item in line[len('truth:'):].split():
        key, _, value = item.partition('=')
        values[key] = [float(v) for v in value.split(',')]
    return values


@pytest.fixture(scope='module')
def work(tmp_path_factory):
    directory = tmp_path_factory.mktemp('board_calibration')
    patient = simulate.patient(1)
    columns = simulate.simulate('slow', 60.0, 101, **patient)
    session = directory / 'session.csv'
    session_io.write_session(session, columns, columns.comments)
    return {'dir': directory, 'session': session, 'robot': candump.robot_frames(session),
            'truth': truth(columns.comments)}


def run_board(work, name, requests, *options):
    log_in = work['dir'] / f'{name}.in.log'
    log_out = work['dir'] / f'{name}.out.log'
    frames = sorted(work['robot'] + requests, key=lambda f: f.time_us)
    candump.write_log(log_in, frames)
    result = subprocess.run([SIM, '--adc-replay', str(work['session']), '--can-in', str(log_in),
                             '--can-out', str(log_out), *map(str, options)],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    return result, candump.read_log(log_out)


def decoded(frames, frame_id):
    out = []
    for f in frames:
        if f.can_id == frame_id:
            assert candump.crc_ok(f)
            out.append((f.time_us, P.decode(f.can_id, f.data)[1]))
    return out


def answers(frames):
    names = P.choices('ConfigResponse', 'Result')
    ops = P.choices('ConfigResponse', 'Operation')
    return [(ops[int(s['Operation'])], names[int(s['Result'])], s['Value'])
            for _, s in decoded(frames, config_tool.RESPONSE_ID)]


def result_of(frames):
    """(record as the calibration file has it, merged page signals) from the first full
    cycle of result pages."""
    reasons = None
    pages = config_tool.CalibrationPages()
    for f in frames:
        if f.can_id == config_tool.STATUS_ID:
            s = P.decode(f.can_id, f.data)[1]
            if s['CalibrationState'] == 3:
                reasons = int(s['Reasons'])
        elif f.can_id == config_tool.RESULT_ID and reasons is not None:
            pages.feed(P.decode(f.can_id, f.data)[1])
            if pages.complete():
                signals = pages.signals()
                return config_tool.calibration_record(signals, reasons), signals
    pytest.fail('no complete result in the log')


def summary(stderr):
    lines = {}
    for line in stderr.splitlines():
        if not line.startswith('armpose-sim: '):
            continue
        head, _, rest = line[len('armpose-sim: '):].partition(': ')
        lines[head] = dict(w.split('=', 1) for w in rest.split() if '=' in w)
    return lines


@pytest.fixture(scope='module')
def accepted(work):
    store = work['dir'] / 'store'
    requests = [candump.config_request('StartCalibration', 'None', COLLECT_S, 1, START_US),
                candump.config_request('AcceptCalibration', 'None', 0.0, 2, ACCEPT_US)]
    result, out = run_board(work, 'accepted', requests, '--storage', store)
    return {'result': result, 'out': out, 'store': store}


def test_the_board_collects_solves_and_stores_on_acceptance(work, accepted):
    out = accepted['out']
    assert answers(out) == [('StartCalibration', 'Ok', COLLECT_S), ('AcceptCalibration', 'Ok', 0)]
    statuses = decoded(out, config_tool.STATUS_ID)
    states = [int(s['CalibrationState']) for _, s in statuses]
    # Collecting from the start, progress rising to the target, one Solving, then Result
    # until the acceptance, and one Idle after it.
    collecting = [s for _, s in statuses if s['CalibrationState'] == 1]
    progress = [s['Collected'] for s in collecting]
    assert progress == sorted(progress) and progress[-1] >= COLLECT_S - 0.2
    assert all(int(s['Target']) == 55 for s in collecting)
    assert states.count(2) == 1 and states[-1] == 0 and states.count(0) == 1
    first_result = states.index(3)
    assert set(states[first_result:-1]) == {3}
    times = [t for t, _ in statuses]
    assert all(b - a >= 100_000 for a, b in zip(times, times[1:]))   # GenMsgDelayTime
    result_times = [t for t, _ in decoded(out, config_tool.RESULT_ID)]
    assert result_times and all(b - a >= 100_000 for a, b in zip(result_times, result_times[1:]))
    assert all(ACCEPT_US > t for t in result_times)

    record, signals = result_of(out)
    assert record['quality'] == {'verdict': 'good', 'reasons': []}
    assert record['samples_used'] >= 54_000
    t = work['truth']
    assert record['upper_arm_m'] == pytest.approx(t['upper_arm'][0], abs=1e-3)
    assert record['forearm_m'] == pytest.approx(t['forearm'][0], abs=2e-3)
    assert record['shoulder_m'] == pytest.approx(t['shoulder'], abs=1e-3)
    assert record['accel_a_m'] == pytest.approx(t['accel_a_pos'], abs=3e-3)
    assert record['accel_b_m'] == pytest.approx(t['accel_b_pos'], abs=3e-3)
    mount_dot = abs(sum(a * b for a, b in zip(record['mount'], t['mount'])))
    assert mount_dot > math.cos(math.radians(0.5) / 2)
    assert 0 < signals['Residual'] < 1e-3

    # Tracking went on while collecting: the posture at 100 Hz throughout.
    posture_times = [f.time_us for f in out if f.can_id == 0x184]
    collecting_end = next(t for t, s in statuses if s['CalibrationState'] == 2)
    during = [t for t in posture_times if START_US < t < collecting_end]
    assert len(during) == pytest.approx((collecting_end - START_US) / 10_000, abs=2)

    s = summary(accepted['result'].stderr)
    assert s['loop']['config_saves'] == '1' and s['loop']['storage_errors'] == '0'
    assert s['calibration']['solves'] == '1' and s['calibration']['accepts'] == '1'
    assert s['board']['watchdog_timeouts'] == '0'


def read_requests(start_us, counter=1):
    names = ['UpperArmLength', 'ForearmLength', 'ShoulderX', 'ShoulderY', 'ShoulderZ', 'MountQ1',
             'MountQ2', 'MountQ3', 'AccelAX', 'AccelAY', 'AccelAZ', 'AccelBX', 'AccelBY',
             'AccelBZ']
    return names, [candump.config_request('Read', n, 0.0, (counter + i) % 16,
                                          start_us + 20_000 * i)
                   for i, n in enumerate(names)]


def test_the_stored_calibration_survives_a_restart(work, accepted):
    record, _ = result_of(accepted['out'])
    names, requests = read_requests(1_000_500)
    result, out = run_board(work, 'restart', requests, '--storage', accepted['store'])
    assert summary(result.stderr)['loop']['settings'] == 'flash'
    got = answers(out)
    assert [a[1] for a in got] == ['Ok'] * len(names)
    values = dict(zip(names, (a[2] for a in got)))
    sign = -1.0 if record['mount'][0] < 0 else 1.0
    expected = {'UpperArmLength': record['upper_arm_m'], 'ForearmLength': record['forearm_m'],
                'ShoulderX': record['shoulder_m'][0], 'ShoulderY': record['shoulder_m'][1],
                'ShoulderZ': record['shoulder_m'][2], 'MountQ1': sign * record['mount'][1],
                'MountQ2': sign * record['mount'][2], 'MountQ3': sign * record['mount'][3],
                'AccelAX': record['accel_a_m'][0], 'AccelAY': record['accel_a_m'][1],
                'AccelAZ': record['accel_a_m'][2], 'AccelBX': record['accel_b_m'][0],
                'AccelBY': record['accel_b_m'][1], 'AccelBZ': record['accel_b_m'][2]}
    # The settings hold the fit's floats; the result frames carry them to 1e-5 (2e-6).
    for name, value in expected.items():
        assert values[name] == pytest.approx(value, abs=6e-6), name
    # No model mismatch with the calibrated geometry, unlike with the defaults.
    assert summary(result.stderr)['app']['model_mismatches'] == '0'


def test_the_file_from_the_frames_drives_the_board_mode(work, accepted):
    record, _ = result_of(accepted['out'])
    path = work['dir'] / 'board.json'
    path.write_text(config_tool.calibration_json(record))
    assert json.loads(path.read_text())['quality']['verdict'] == 'good'
    names, requests = read_requests(500_500)
    result, out = run_board(work, 'from_file', requests, '--calibration', path)
    assert summary(result.stderr)['loop']['settings'] == 'defaults'
    values = dict(zip(names, (a[2] for a in answers(out))))
    assert values['ShoulderY'] == pytest.approx(record['shoulder_m'][1], abs=1e-7)
    assert values['AccelBZ'] == pytest.approx(record['accel_b_m'][2], abs=1e-7)
    assert summary(result.stderr)['app']['model_mismatches'] == '0'


def test_a_poor_or_rejected_result_changes_nothing(work):
    store = work['dir'] / 'poor'
    requests = [candump.config_request('AcceptCalibration', 'None', 0.0, 1, 100_500),
                candump.config_request('StartCalibration', 'None', 0.0, 2, START_US),
                candump.config_request('FinishCalibration', 'None', 0.0, 3, 10_000_500),
                candump.config_request('AcceptCalibration', 'None', 0.0, 4, 13_000_500),
                candump.config_request('RejectCalibration', 'None', 0.0, 5, 13_100_500),
                candump.config_request('StartCalibration', 'None', 40.0, 6, 14_000_500),
                candump.config_request('RejectCalibration', 'None', 0.0, 7, 20_000_500)]
    names, reads = read_requests(21_000_500, counter=8)
    result, out = run_board(work, 'poor', requests + reads, '--storage', store)
    got = answers(out)
    assert [a[:2] for a in got[:7]] == [
        ('AcceptCalibration', 'BadRequest'), ('StartCalibration', 'Ok'),
        ('FinishCalibration', 'Ok'), ('AcceptCalibration', 'OutOfRange'),
        ('RejectCalibration', 'Ok'), ('StartCalibration', 'Ok'), ('RejectCalibration', 'Ok')]
    assert got[2][2] == pytest.approx(9.8, abs=0.1)        # the seconds collected
    record, _ = result_of(out)
    assert record['quality']['verdict'] == 'poor'
    assert config_tool.REASON_TEXTS[0] in record['quality']['reasons']
    values = dict(zip(names, (a[2] for a in got[7:])))
    assert values['UpperArmLength'] == pytest.approx(0.30)
    assert values['ShoulderX'] == 0 and values['MountQ1'] == 0 and values['AccelAX'] == 0
    assert values['AccelAZ'] == pytest.approx(-0.10)
    s = summary(result.stderr)
    assert s['loop']['config_saves'] == '0'
    assert not (store / 'slot0.bin').read_bytes().strip(b'\xff')


# --- config_tool against a simulated board ---------------------------------------------

class CalibratingBoard(threading.Thread):
    """Answers the calibration requests on a virtual bus as the board does, with a canned
    result: Start -> collecting (status frames), then the result pages; Accept/Reject."""

    def __init__(self, channel, result_signals, reasons=0):
        super().__init__(daemon=True)
        self.bus = can.Bus(interface='virtual', channel=channel, receive_own_messages=False)
        self.result = result_signals
        self.reasons = reasons
        self.state = 0
        self.collected = 0.0
        self.stop = threading.Event()
        self.operations = []
        self.writes = {}
        self.counter = 0

    def send(self, name, signals, counter=None):
        if counter is None:
            counter = self.counter
            self.counter = P.next_counter(self.counter)
        frame_id, data = P.encode(name, signals, counter)
        self.bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))

    def answer(self, request, result=0, value=None):
        self.send('ConfigResponse', {'Operation': request['Operation'], 'Result': result,
                                     'ParameterId': request['ParameterId'],
                                     'Value': request['Value'] if value is None else value},
                  counter=int(request['Counter']))

    def status(self):
        self.send('CalibrationStatus', {'CalibrationState': self.state,
                                        'Verdict': 0 if self.state != 3 else
                                        (1 if self.reasons == 0 else 2),
                                        'Reasons': self.reasons if self.state == 3 else 0,
                                        'Collected': self.collected, 'Target': 30})

    def run(self):
        page = 0
        while not self.stop.is_set():
            msg = self.bus.recv(0.01)
            if msg is not None and msg.arbitration_id == config_tool.REQUEST_ID:
                _, request = P.decode_message(msg)
                op = P.choices('ConfigRequest', 'Operation')[int(request['Operation'])]
                self.operations.append(op)
                if op == 'StartCalibration':
                    self.state, self.collected = 1, 0.0
                    self.answer(request, value=30.0)
                elif op == 'AcceptCalibration':
                    self.state = 0
                    self.answer(request)
                elif op == 'RejectCalibration':
                    self.state = 0
                    self.answer(request)
                elif op == 'Write':
                    self.writes[int(request['ParameterId'])] = request['Value']
                    self.answer(request)
                else:
                    self.answer(request, result=5)
            if self.state == 1:
                self.collected += 3.0
                if self.collected >= 30.0:
                    self.state = 3
                self.status()
            elif self.state == 3:
                self.status()
                page_signals = {'Page': page}
                page_signals.update({k: v for k, v in self.result.items()
                                     if k in PAGE_SIGNALS[page]})
                self.send('CalibrationResult', page_signals)
                page = (page + 1) % config_tool.CALIBRATION_PAGES

    def close(self):
        self.stop.set()
        self.join(2)
        self.bus.shutdown()


RESULT_MESSAGE = P.message('CalibrationResult')
PAGE_SIGNALS = {page: {s.name for s in RESULT_MESSAGE.signals
                       if s.multiplexer_ids and page in s.multiplexer_ids}
                for page in range(config_tool.CALIBRATION_PAGES)}


def canned_result():
    values = {s.name: 0.0 for s in RESULT_MESSAGE.signals if s.multiplexer_ids}
    values.update(UpperArm=0.31, Forearm=0.28, ShoulderX=0.01, ShoulderY=-0.06, ShoulderZ=0.04,
                  MountQ0=0.999998, MountQ1=-0.002, AccelAX=-0.03, AccelAZ=-0.13,
                  AccelBZ=-0.25, GyroBiasX=0.0297, SdUpperArm=8e-05, SamplesUsed=55000,
                  WindowsUsed=1100, Iterations=20, Residual=0.00015)
    return values


@pytest.fixture
def channel():
    return f'calibration-{time.monotonic_ns()}'


def tool(channel, *args, ask=None):
    parser = config_tool.build_parser()
    parsed = parser.parse_args(['--interface', 'virtual', '--channel', channel, *args])
    bus = can.Bus(interface='virtual', channel=channel)
    try:
        client = config_tool.ConfigClient(bus, 1.0, 1, 0)
        return config_tool.run_command(client, parsed, ask=ask)
    finally:
        bus.shutdown()


def test_config_tool_calibrate_accepts_with_the_flag(channel, tmp_path, capsys):
    board = CalibratingBoard(channel, canned_result())
    board.start()
    try:
        out = tmp_path / 'cal.json'
        status = tool(channel, 'calibrate', '--wait', '10', '--output', str(out), '--accept')
    finally:
        board.close()
    text = capsys.readouterr().out
    assert status == config_tool.EXIT_OK, text
    assert board.operations == ['StartCalibration', 'AcceptCalibration']
    assert 'Collecting: ' in text and 'calibration: good, 55000 samples' in text
    record = json.loads(out.read_text())
    assert record['upper_arm_m'] == pytest.approx(0.31)
    assert record['shoulder_m'] == pytest.approx([0.01, -0.06, 0.04])
    assert record['uncertainty']['upper_arm_m'] == pytest.approx(8e-05)
    assert record['quality'] == {'verdict': 'good', 'reasons': []}
    assert record['samples_used'] == 55000
    # armpose-sim reads what the tool writes (the empty session fails after the file).
    run = subprocess.run([SIM, '--calibration', str(out), '--input', '/dev/null',
                          '--output', str(tmp_path / 'p.csv')], capture_output=True, text=True)
    assert str(out) not in run.stderr, run.stderr


def test_config_tool_calibrate_asks_and_rejects_a_poor_result(channel, capsys):
    board = CalibratingBoard(channel, canned_result())
    board.start()
    try:
        assert tool(channel, 'calibrate', '--wait', '10', ask=lambda prompt: False) == \
            config_tool.EXIT_OK
    finally:
        board.close()
    assert board.operations == ['StartCalibration', 'RejectCalibration']
    assert 'rejected' in capsys.readouterr().out

    poor = CalibratingBoard(channel + 'p', canned_result(), reasons=1 | 8)
    poor.start()
    try:
        asked = []
        assert tool(channel + 'p', 'calibrate', '--wait', '10', '--accept',
                    ask=asked.append) == config_tool.EXIT_RESULT
    finally:
        poor.close()
    assert poor.operations == ['StartCalibration', 'RejectCalibration'] and asked == []
    text = capsys.readouterr().out
    assert 'calibration: poor' in text and config_tool.REASON_TEXTS[3] in text


def test_config_tool_apply_writes_the_file(channel, tmp_path, capsys):
    path = tmp_path / 'cal.json'
    path.write_text(json.dumps({
        'upper_arm_m': 0.31, 'forearm_m': 0.28, 'shoulder_m': [0.01, -0.06, 0.04],
        'mount': [-0.6, 0.0, 0.0, -0.8], 'accel_a_m': [-0.03, 0.0, -0.13],
        'accel_b_m': [-0.05, 0.0, -0.25], 'gyro_bias_radps': [0, 0, 0]}))
    board = CalibratingBoard(channel, canned_result())
    board.start()
    try:
        assert tool(channel, 'apply', str(path)) == config_tool.EXIT_OK
    finally:
        board.close()
    w = board.writes
    assert w[1] == pytest.approx(0.31) and w[10] == pytest.approx(-0.06)
    assert w[14] == pytest.approx(0.8)            # q0 >= 0: the other sign of the same rotation
    assert w[12] == 0 and w[20] == pytest.approx(-0.25)
    assert len(w) == 14
    bad = tmp_path / 'bad.json'
    bad.write_text('{"upper_arm_m": "x"}')
    assert tool(channel, 'apply', str(bad)) == config_tool.EXIT_USAGE
