"""armpose-sim's log mode (--adc-replay with --can-in/--can-out): the board's whole
application loop on a session's ADC rows, its bus a pair of candump logs.

A simulated session becomes the robot's log (python -m armpose.candump robot-log); the
frames the board sends are decoded with cantools against firmware/can/armpose.dbc and held
to the ADC mode (--adc, the application without the loop) on the same session, to their
counters and CRCs, their counts and rates; corrupted input frames, configuration requests,
a robot that stops, error frames and the --storage round trip each get a log of their own.
Runs the sanitized build (env ARMPOSE_SIM overrides the path)."""
import math
import os
import re
import subprocess

import numpy as np
import pytest

from armpose import can_protocol, candump, session as session_io, simulate

REPO = os.path.normpath(os.path.join(os.path.dirname(__file__), '..', '..'))
SIM = os.path.abspath(os.environ.get('ARMPOSE_SIM')
                      or os.path.join(REPO, 'build', 'host-san', 'armpose-sim'))
PYTHON_ENV = dict(os.environ, PYTHONPATH=os.path.join(REPO, 'scripts'))

DURATION_S = 2.0
ROWS = 2001
POSTURE_SAMPLES = 201         # 100 Hz over 2 s, the first row included
STATUS_CYCLES = 21            # 10 Hz
STATE_INITIALISING, STATE_TRACKING, STATE_FAULT = 2, 3, 4
FLAG_RESTARTED = 512
# The posture angles go out in 0.01 deg: half of it, plus the float arithmetic of the
# rad-to-deg conversion before the rounding (an ulp of 180 deg is 1.5e-5 deg).
ANGLE_BOUND_DEG = 0.005 + 2e-5
QUAT_BOUND = 0.5 / 32767 + 1e-6
REJECT_REASONS = ('unknown_id', 'bad_dlc', 'bad_crc', 'counter_repeated', 'counter_jump',
                  'out_of_range', 'orphan_half')


@pytest.fixture(scope='module', autouse=True)
def binary():
    if not os.access(SIM, os.X_OK):
        pytest.fail(f'{SIM} not built: run `make {os.path.relpath(SIM, REPO)}` '
                    '(or set ARMPOSE_SIM)')


@pytest.fixture(scope='module')
def db():
    return can_protocol.DATABASE


@pytest.fixture(scope='module')
def work(tmp_path_factory):
    """A 2 s fast session, its robot log (through the converter's command line), and the
    ADC mode's posture for the session with the hand pose as the board receives it."""
    directory = tmp_path_factory.mktemp('can_file')
    columns = simulate.simulate('fast', DURATION_S, 4)
    session = directory / 'session.csv'
    session_io.write_session(session, columns, columns.comments)
    robot = directory / 'robot.log'
    subprocess.run([os.path.join(REPO, '.venv', 'bin', 'python'), '-m', 'armpose.candump',
                    'robot-log', '--session', str(session), '--output', str(robot)],
                   check=True, env=PYTHON_ENV, capture_output=True)
    frames = candump.read_log(robot)
    # The ADC mode takes the pose from the session's columns: give it the CAN-quantised
    # pose (5e-5 m, 1/32767), decoded as the board decodes it, so that both see the same
    # input. With the session's own pose the angles differ by up to ~0.016 deg here: the
    # robot's quantisation, not the board's.
    quantised = dict(columns)
    poses = [candump.board_hand_pose(frames[2 * i], frames[2 * i + 1]) for i in range(ROWS)]
    for k, axis in enumerate('xyz'):
        quantised[f'wrist_{axis}'] = np.array([p[0][k] for p in poses], dtype=float)
    for k in range(4):
        quantised[f'hand_q{k}'] = np.array([p[1][k] for p in poses], dtype=float)
    quantised_path = directory / 'quantised.csv'
    session_io.write_session(quantised_path, quantised, columns.comments)
    adc_path = directory / 'adc.csv'
    subprocess.run([SIM, '--adc', '--input', str(quantised_path), '--output', str(adc_path),
                    '--quiet'], check=True, capture_output=True)
    return {'dir': directory, 'columns': columns, 'session': session, 'robot': robot,
            'frames': frames, 'adc': session_io.read_posture(adc_path)}


def run_sim(*args):
    return subprocess.run([SIM, *map(str, args)], capture_output=True, text=True, timeout=120)


def run_board(work, frames, name, *options, check=True):
    """The log mode on `frames` (a list of candump.Frame): (result, output frames)."""
    log_in = work['dir'] / f'{name}.in.log'
    log_out = work['dir'] / f'{name}.out.log'
    candump.write_log(log_in, frames)
    result = run_sim('--adc-replay', work['session'], '--can-in', log_in, '--can-out', log_out,
                     *options)
    if check:
        assert result.returncode == 0, result.stderr
    return result, (candump.read_log(log_out) if log_out.exists() else None)


def summary(stderr):
    """key=value of the summary lines, by the word before the first colon ('app', 'can'...)."""
    found = {}
    for line in stderr.splitlines():
        match = re.match(r'armpose-sim: (\w+): (.*)', line)
        if match:
            found[match.group(1)] = dict(re.findall(r'(\w+)=([\w,.-]+)', match.group(2)))
    return found


def with_frames(frames, extra):
    """frames with `extra` merged in by time; an extra frame goes after the frames of its
    time (the sort is stable and the robot's frames come first)."""
    return sorted(list(frames) + list(extra), key=lambda f: f.time_us)


def row_us(row):
    return row * 1000


def posture_at(samples, t_us):
    return next(s for s in samples if s['time_us'] == t_us)


def check_stream(frames, ids):
    """Every frame of `ids` has a good CRC; counters step by 1 per group of len(ids)."""
    mine = [f for f in frames if f.can_id in ids]
    assert all(candump.crc_ok(f) and len(f.data) == 8 for f in mine)
    assert len(mine) % len(ids) == 0
    for k in range(0, len(mine), len(ids)):
        group = mine[k:k + len(ids)]
        assert [f.can_id for f in group] == list(ids)
        assert {candump.counter_of(f.data) for f in group} == {(k // len(ids)) % 16}
    return len(mine) // len(ids)


# --- A clean robot log --------------------------------------------------------------------

@pytest.fixture(scope='module')
def clean(work):
    return run_board(work, work['frames'], 'clean')


def test_clean_log_gives_the_adc_modes_posture(work, clean, db):
    result, out = clean
    samples, counts = candump.decode_posture(out)
    assert counts == {'bad_crc': 0, 'bad_dlc': 0, 'incomplete': 0,
                      'frames': 5 * POSTURE_SAMPLES}
    assert len(samples) == POSTURE_SAMPLES
    adc = work['adc']
    worst_deg = worst_q = 0.0
    for k, sample in enumerate(samples):
        row = 10 * k
        # Sent at the virtual time: the time of the frame whose step published it.
        assert sample['time_us'] == row_us(row)
        assert sample['t'] == pytest.approx(adc['t'][row], abs=1e-9)
        for i in range(1, 8):
            worst_deg = max(worst_deg, abs(sample[f'theta{i}_deg']
                                           - math.degrees(adc[f'theta{i}'][row])))
        # q1..q3 are sent (q0 >= 0 is rebuilt from them, with a larger error near 0).
        qs = np.array([adc[f'qs{j}'][row] for j in range(4)])
        qs = -qs if qs[0] < 0 else qs
        worst_q = max(worst_q, max(abs(qs[j] - sample[f'qs{j}']) for j in (1, 2, 3)))
        assert sample['flags'] == int(adc['flags'][row]) & 0xffff
    assert worst_deg <= ANGLE_BOUND_DEG, f'worst angle difference {worst_deg:.6f} deg'
    assert worst_q <= QUAT_BOUND
    assert samples[0]['app_state'] == STATE_INITIALISING
    assert samples[-1]['app_state'] == STATE_TRACKING


def test_clean_log_frame_counts_counters_and_crcs(clean, db):
    result, out = clean
    assert {f.interface for f in out} == {'vcan0'}
    assert {f.can_id for f in out} == set(candump.POSTURE_IDS + candump.STATUS_IDS)
    assert check_stream(out, candump.POSTURE_IDS) == POSTURE_SAMPLES
    assert check_stream(out, candump.STATUS_IDS) == STATUS_CYCLES
    assert len(out) == 5 * POSTURE_SAMPLES + 3 * STATUS_CYCLES
    times = [f.time_us for f in out]
    assert times == sorted(times)
    cycles, counts = candump.decode_status(out)
    assert [c['time_us'] for c in cycles] == [row_us(100 * k) for k in range(STATUS_CYCLES)]
    for cycle in cycles:
        assert cycle['RejectedCanFrames'] == 0 and cycle['IncompletePoses'] == 0
        assert cycle['LostAdcFrames'] == 0 and cycle['RejectedSamples'] == 0
        assert cycle['ConfigSource'] == 0 and cycle['PoseFault'] == 0
        assert cycle['StalePose'] == 0 and cycle['ChannelFaults'] == 0
        assert cycle['CanErrorPassive'] == 0 and cycle['CanBusOffSeen'] == 0


def test_clean_log_summary(clean):
    result, _ = clean
    s = summary(result.stderr)
    assert result.stderr.startswith(f'armpose-sim: {ROWS} samples, 0 rejected, ')
    assert s['app']['state'] == 'tracking' and s['app']['faults'] == 'none'
    assert s['app']['frames'] == s['app']['poses_received'] == str(ROWS)
    assert s['app']['restarts'] == '0' and s['app']['pose_losses'] == '0'
    assert s['loop'] == {'boot': 'ok', 'settings': 'defaults', 'tx_dropped': '0',
                         'tx_clamped_values': '0', 'config_requests': '0',
                         'config_saves': '0', 'storage_errors': '0', 'tx_unsent': '0'}
    assert s['can']['received'] == str(2 * ROWS)
    assert s['can']['transmitted'] == str(5 * POSTURE_SAMPLES + 3 * STATUS_CYCLES)
    for key in ('filtered', 'error_frames', 'tx_busy', 'tx_errors', 'rx_overruns',
                'bus_off_events') + REJECT_REASONS:
        assert s['can'][key] == '0', key
    assert s['board'] == {'pacing': 'log', 'released': str(ROWS), 'watchdog_timeouts': '0',
                          'fault_led': 'off'}


def test_output_is_reproducible_and_quiet_is_quiet(work, clean):
    _, out = clean
    result, again = run_board(work, work['frames'], 'again', '--quiet')
    assert result.stderr == ''
    assert again == out
    to_stdout = run_sim('--adc-replay', work['session'], '--can-in', work['robot'],
                        '--can-out', '-', '--quiet')
    assert to_stdout.returncode == 0, to_stdout.stderr
    assert to_stdout.stdout == (work['dir'] / 'again.out.log').read_text()


def test_posture_converter_writes_the_samples(work, clean):
    _, out = clean
    csv = work['dir'] / 'posture.csv'
    result = subprocess.run([os.path.join(REPO, '.venv', 'bin', 'python'), '-m',
                             'armpose.candump', 'posture', '--log',
                             str(work['dir'] / 'clean.out.log'), '--output', str(csv)],
                            env=PYTHON_ENV, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert f'{POSTURE_SAMPLES} posture samples' in result.stderr
    lines = csv.read_text().splitlines()
    assert lines[0].split(',') == candump.POSTURE_CSV_COLUMNS
    assert len(lines) == 1 + POSTURE_SAMPLES
    samples, _ = candump.decode_posture(out)
    first = dict(zip(candump.POSTURE_CSV_COLUMNS, lines[1].split(',')))
    assert first['t'] == '0.000000' and first['counter'] == '0'
    assert float(first['theta4']) == pytest.approx(samples[0]['theta4'], rel=1e-8)


# --- Corrupted frames ---------------------------------------------------------------------

def corrupt(frames):
    """The clean log with one fault of each kind, at rows far enough apart that each one's
    consequences are over before the next."""
    out = []
    wrist_row = {}
    for frame in frames:
        row = frame.time_us // 1000
        if frame.can_id == candump.HAND_POSE_WRIST_ID:
            wrist_row[row] = frame
        if row == 100 and frame.can_id == candump.HAND_POSE_WRIST_ID:
            data = bytearray(frame.data)
            data[2] ^= 0x10                                   # CRC no longer matches
            frame = frame._replace(data=bytes(data))
        elif row == 200 and frame.can_id == candump.HAND_POSE_ORIENTATION_ID:
            frame = frame._replace(data=frame.data[:7])       # DLC 7
        elif row == 300 and frame.can_id == candump.HAND_POSE_WRIST_ID:
            continue                                          # half a pose lost
        elif row == 600 and frame.can_id == candump.HAND_POSE_WRIST_ID:
            # raw -32768 is outside the signal's range; sealed, so only the range fails
            data = bytearray(frame.data)
            data[0:2] = (-32768).to_bytes(2, 'little', signed=True)
            data[7] = candump.frame_crc(frame.can_id, data)
            frame = frame._replace(data=bytes(data))
        elif row == 700 and frame.can_id == candump.HAND_POSE_ORIENTATION_ID:
            # a counter 8 ahead reads as going backwards: rejected, and the next is too
            data = bytearray(frame.data)
            data[6] = (data[6] & 0xf0) | ((data[6] + 8) & 0x0f)
            data[7] = candump.frame_crc(frame.can_id, data)
            frame = frame._replace(data=bytes(data))
        out.append(frame)
        if row == 400 and frame.can_id == candump.HAND_POSE_ORIENTATION_ID:
            out.append(frame)                                 # a duplicate
        if row == 500 and frame.can_id == candump.HAND_POSE_ORIENTATION_ID:
            out.append(candump.Frame(frame.time_us, 'vcan0', 0x123, bytes(8)))
            out.append(frame._replace(kind='extended'))       # 0x00000100, 29-bit
    return out


def test_corrupted_frames_are_counted_by_reason_and_never_used(work, clean, db):
    result, out = run_board(work, corrupt(work['frames']), 'corrupt')
    s = summary(result.stderr)
    # Each damaged half leaves its partner an orphan when the next pose starts; the counter
    # jump costs two orientation frames (the jump, then the step back), so two poses.
    expected = {'unknown_id': '0', 'bad_dlc': '1', 'bad_crc': '1', 'counter_repeated': '1',
                'counter_jump': '2', 'out_of_range': '1', 'orphan_half': '6'}
    assert {k: s['can'][k] for k in REJECT_REASONS} == expected
    # The unknown and the extended identifier never pass the board's filters.
    assert s['can']['filtered'] == '2'
    assert s['app']['poses_received'] == str(ROWS - 6)
    assert s['app']['state'] == 'tracking' and s['app']['samples_pose_stale'] == '0'
    cycles, _ = candump.decode_status(out)
    assert cycles[-1]['RejectedCanFrames'] == 6        # the frames dropped on receipt
    assert cycles[-1]['IncompletePoses'] == 6
    assert [c['RejectedCanFrames'] for c in cycles[:2]] == [0, 1]   # at 0.0, 0.1 s
    samples, counts = candump.decode_posture(out)
    assert len(samples) == POSTURE_SAMPLES and counts['bad_crc'] == 0


# --- Configuration requests ---------------------------------------------------------------

def requests(*specs):
    """ConfigRequest frames, half a millisecond after the row given: (row, op, param, value,
    counter)."""
    return [candump.config_request(op, param, value, counter, row_us(row) + 500)
            for row, op, param, value, counter in specs]


def responses(frames, db):
    found = []
    for f in frames:
        if f.can_id == candump.CONFIG_RESPONSE_ID:
            assert candump.crc_ok(f)
            found.append((f.time_us, db.decode_message(f.can_id, f.data)))
    return found


def test_configuration_requests_are_answered(work, db):
    bad = candump.config_request('Read', 'UpperArmLength', 0, 6, row_us(1250) + 500)
    bad = bad._replace(data=bad.data[:7] + bytes([bad.data[7] ^ 1]))
    extra = requests((1100, 'Write', 'PostureRate', 50, 1),
                     (1150, 'Write', 'PostureRate', 7, 2),
                     (1160, 'Write', 'PostureRate', 7, 2),      # a duplicate: dropped
                     (1200, 'SaveToFlash', 'None', 0, 3),
                     (1300, 'Write', 'UpperArmLength', 0.31, 4),
                     (1400, 'Read', 'UpperArmLength', 0, 5)) + [bad]
    result, out = run_board(work, with_frames(work['frames'], extra), 'config')
    got = responses(out, db)
    # Received before the next row's frame, queued, and sent at the end of the poll that
    # then takes that frame: stamped with the next row's time.
    assert [t for t, _ in got] == [row_us(r + 1) for r in (1100, 1150, 1200, 1300, 1400)]
    answers = [(m['Operation'], m['ParameterId'], m['Result'], m['Counter']) for _, m in got]
    assert [tuple(str(v) for v in a) for a in answers] == [
        ('Write', 'PostureRate', 'Ok', '1'),
        ('Write', 'PostureRate', 'OutOfRange', '2'),   # 7 Hz does not divide 1000 Hz
        ('SaveToFlash', 'None', 'Busy', '3'),          # not while tracking
        ('Write', 'UpperArmLength', 'Ok', '4'),
        ('Read', 'UpperArmLength', 'Ok', '5')]
    assert [m['Value'] for _, m in got[:2]] == [50, 50]
    assert got[3][1]['Value'] == pytest.approx(0.31, abs=1e-7)
    assert got[4][1]['Value'] == got[3][1]['Value']
    s = summary(result.stderr)
    assert s['loop']['config_requests'] == '5' and s['loop']['config_saves'] == '0'
    assert s['can']['counter_repeated'] == '1' and s['can']['bad_crc'] == '1'
    assert s['app']['restarts'] == '1'                 # the new geometry

    samples, _ = candump.decode_posture(out)
    # A rate change keeps the output schedule and is taken at its next publication (row
    # 1110): every 10 ms before, every 20 ms after. A new geometry re-initialises the
    # application, schedule included: the posture goes out from the next frame (row 1301)
    # on, the estimator initialising again.
    times = [s['time_us'] for s in samples]
    assert times == ([row_us(r) for r in range(0, 1111, 10)]
                     + [row_us(r) for r in range(1130, 1300, 20)]
                     + [row_us(r) for r in range(1301, ROWS, 20)])
    assert posture_at(samples, row_us(1290))['app_state'] == STATE_TRACKING
    assert posture_at(samples, row_us(1301))['app_state'] == STATE_INITIALISING


def test_a_robot_that_stops_gives_a_pose_fault(work, db):
    kept = [f for f in work['frames'] if f.time_us <= row_us(1000)]
    result, out = run_board(work, kept, 'stop')
    # The last pose came before row 1000's frame, stamped 0.999 s; 500 ms later it is lost.
    samples, _ = candump.decode_posture(out)
    assert len(samples) == POSTURE_SAMPLES
    for sample in samples:
        if sample['time_us'] >= row_us(1500):
            assert sample['app_state'] == STATE_FAULT, sample['t']
        elif sample['time_us'] >= row_us(1100):
            assert sample['app_state'] == STATE_TRACKING, sample['t']
    cycles, _ = candump.decode_status(out)
    by_time = {c['time_us']: c for c in cycles}
    assert by_time[row_us(1000)]['StalePose'] == 0
    assert by_time[row_us(1400)]['StalePose'] == 1 and by_time[row_us(1400)]['PoseFault'] == 0
    assert all(by_time[row_us(r)]['PoseFault'] == 1 for r in range(1500, ROWS, 100))
    s = summary(result.stderr)
    assert s['app']['state'] == 'fault' and s['app']['faults'] == 'pose-lost'
    assert s['app']['pose_losses'] == '1' and s['app']['poses_received'] == '1001'
    assert s['board']['fault_led'] == 'on'
    assert 'armpose-sim: fault LED on (t=1.500000 s)' in result.stderr.splitlines()


def test_error_frames_set_the_bus_status(work, db):
    def error(row, error_class, controller=0):
        data = bytes([0, controller, 0, 0, 0, 0, 0x80, 0])
        return candump.Frame(row_us(row) + 500, 'vcan0', error_class, data, 'error')
    extra = [error(500, 0x004, 0x20),     # controller: TX error-passive
             error(800, 0x004, 0x40),     # controller: back to error-active
             error(1000, 0x040),          # bus-off
             error(1100, 0x100)]          # restarted
    result, out = run_board(work, with_frames(work['frames'], extra), 'errors')
    cycles, _ = candump.decode_status(out)
    passive = {c['time_us'] // 1000: c['CanErrorPassive'] for c in cycles}
    bus_off = {c['time_us'] // 1000: c['CanBusOffSeen'] for c in cycles}
    # Each error frame comes after the status cycle of its row.
    assert [passive[r] for r in (500, 600, 700, 800, 900)] == [0, 1, 1, 1, 0]
    assert [bus_off[r] for r in (1000, 1100, 1200, 2000)] == [0, 1, 1, 1]
    s = summary(result.stderr)
    assert s['can']['error_frames'] == '4' and s['can']['bus_off_events'] == '1'
    assert s['can']['error_passive'] == '0' and s['can']['bus_off'] == '0'
    assert s['can']['received'] == str(2 * ROWS)
    assert 'armpose-sim: CAN vcan0: bus-off (t=1.000000 s)' in result.stderr


# --- Storage ------------------------------------------------------------------------------

def status_sources(out):
    return {c['ConfigSource'] for c in candump.decode_status(out)[0]}


def test_storage_round_trip_after_a_pose_loss(work, db, tmp_path):
    storage = tmp_path / 'flash'
    kept = [f for f in work['frames'] if f.time_us <= row_us(1000)]
    extra = requests((1600, 'Write', 'UpperArmLength', 0.31, 1),
                     (1700, 'SaveToFlash', 'None', 0, 2))
    result, out = run_board(work, with_frames(kept, extra), 'save', '--storage', storage)
    assert [str(m['Result']) for _, m in responses(out, db)] == ['Ok', 'Ok']
    assert summary(result.stderr)['loop']['config_saves'] == '1'
    # Defaults until the save, flash after it.
    sources = [c['ConfigSource'] for c in candump.decode_status(out)[0]]
    assert sources[0] == 0 and sources[-1] == 1
    assert sources == sorted(sources)
    assert sorted(os.listdir(storage)) == ['slot0.bin', 'slot1.bin']
    assert all(os.path.getsize(storage / n) == 16384 for n in os.listdir(storage))

    extra = requests((100, 'Read', 'UpperArmLength', 0, 1))
    result, out = run_board(work, with_frames(work['frames'], extra), 'load',
                            '--storage', storage)
    assert summary(result.stderr)['loop']['settings'] == 'flash'
    assert status_sources(out) == {1}
    (_, answer), = responses(out, db)
    assert str(answer['Result']) == 'Ok'
    assert answer['Value'] == pytest.approx(0.31, abs=1e-7)

    # Without --storage the flash is RAM, erased at every start.
    result, out = run_board(work, work['frames'], 'ram')
    assert status_sources(out) == {0}


def test_storage_round_trip_before_the_first_pose(work, db, tmp_path):
    """Requests 2 and 1 ms before the robot's first pose: the log is aligned on that pose,
    so they come before the first row, while the board waits for a pose."""
    storage = tmp_path / 'flash'
    shifted = [f._replace(time_us=f.time_us + 1_000_000) for f in work['frames']]
    extra = [candump.config_request('Write', 'PostureRate', 50, 1, 998_000),
             candump.config_request('SaveToFlash', 'None', 0, 2, 999_000)]
    result, out = run_board(work, extra + shifted, 'early', '--storage', storage)
    got = responses(out, db)
    assert [str(m['Result']) for _, m in got] == ['Ok', 'Ok']
    assert [t for t, _ in got] == [0, 0]               # before any frame: t_0
    samples, _ = candump.decode_posture(out)
    assert len(samples) == 101                         # 50 Hz from the first row

    result, out = run_board(work, work['frames'], 'early-load', '--storage', storage)
    assert summary(result.stderr)['loop']['settings'] == 'flash'
    assert status_sources(out) == {1}
    samples, _ = candump.decode_posture(out)
    assert [s['time_us'] for s in samples] == [row_us(r) for r in range(0, ROWS, 20)]


def test_a_slot_file_of_the_wrong_size_is_refused(work, tmp_path):
    storage = tmp_path / 'flash'
    storage.mkdir()
    (storage / 'slot0.bin').write_bytes(b'\xff' * 100)
    result, out = run_board(work, work['frames'], 'badslot', '--storage', storage, check=False)
    assert result.returncode == 2
    assert 'slot0.bin: 100 bytes, a storage slot has 16384' in result.stderr
    assert out is None


# --- Command line -------------------------------------------------------------------------

def test_help_documents_the_board_modes():
    text = run_sim('--help').stdout
    for option in ('--adc-replay', '--can-in', '--can-out', '--can ', '--storage',
                   '--pace-timeout', '--start-timeout'):
        assert option in text
    for phrase in ('Board modes', 'Log mode', 'Live mode', 'Aligned time', 'ready on IFACE',
                   'SIGTERM', 'virtual'):
        assert phrase in text


@pytest.mark.parametrize('extra, message', [
    ([], '--adc-replay needs a bus: --can-in LOG --can-out LOG, or --can IFACE'),
    (['--can-in', 'R'], '--can-in needs --can-out'),
    (['--can-out', 'O'], '--can-out needs --can-in'),
    (['--can', 'vcan0', '--can-in', 'R', '--can-out', 'O'], 'exclude each other'),
    (['--can-in', 'R', '--can-out', 'O', '--pace-timeout', '10'],
     '--pace-timeout applies to the live mode (--can) only'),
    (['--can-in', 'R', '--can-out', 'O', '--input', 'S'], '--input cannot be used with'),
    (['--can-in', 'R', '--can-out', 'O', '--adc'], '--adc cannot be used with --adc-replay'),
    (['--can-in', 'R', '--can-out', 'O', '--no-gate'], 'the application always runs'),
    (['--can-in', '-', '--can-out', 'O'], 'a file, not standard input'),
    (['--can', 'a-sixteen-chars!'], '--can: an interface name has 1 to 15 characters'),
    (['--can', 'vcan0', '--pace-timeout', '0'], 'expected whole milliseconds'),
    (['--can', 'vcan0', '--start-timeout', '1e3'], 'expected whole milliseconds'),
])
def test_wrong_combinations_are_refused(extra, message):
    result = run_sim('--adc-replay', 'S', *extra)
    assert result.returncode == 2
    assert message in result.stderr
    assert "Try 'armpose-sim --help'" in result.stderr


@pytest.mark.parametrize('option', ['--can-in', '--can-out', '--can', '--storage',
                                    '--pace-timeout', '--start-timeout'])
def test_board_options_need_adc_replay(option):
    result = run_sim('--input', 'S', '--output', 'O', option, '1')
    assert result.returncode == 2
    assert f'{option} needs --adc-replay SESSION.csv' in result.stderr


@pytest.mark.parametrize('options, rule', [
    (['--upper-arm', '-0.3'], '--upper-arm -0.3: upper_arm_m must be within [0.1, 0.6] m'),
    (['--upper-arm', '0x10'], '--upper-arm 16: upper_arm_m must be within [0.1, 0.6] m'),
    (['--upper-arm', '0.2'],
     '--accel-b (not given, 0.22): accel_b_m must lie between the shoulder and the elbow '
     '(z within [-upper_arm_m, 0])'),
    (['--handle-offset', '0,0,0,0'],
     '--handle-offset 0,0,0,0: handle_offset must be a unit quaternion '
     '(norm within 1e-3 of 1)'),
])
def test_invalid_geometry_is_a_usage_error(work, options, rule):
    result, out = run_board(work, work['frames'], 'geometry', *options, check=False)
    assert result.returncode == 2
    assert result.stderr == f'armpose-sim: invalid configuration: {rule}\n'
    assert out is None


def test_geometry_options_reach_the_application(work, db):
    _, out = run_board(work, work['frames'], 'geometry-ok', '--upper-arm', '0.31')
    extra = requests((10, 'Read', 'UpperArmLength', 0, 1))
    result, out = run_board(work, with_frames(work['frames'], extra), 'geometry-read',
                            '--upper-arm', '0.31')
    (_, answer), = responses(out, db)
    assert answer['Value'] == pytest.approx(0.31, abs=1e-7)
    assert summary(result.stderr)['app']['restarts'] == '0'


@pytest.mark.parametrize('line, message', [
    ('(0.001500) vcan0 123#00112233', None),
    ('# a comment, as canplayer skips it', None),
    ('(0.001500)vcan0 100#00', 'not a candump -L line: timestamp must have exactly 6 digits'),
    ('(0.0015) vcan0 100#00', 'not a candump -L line: timestamp must have exactly 6 digits'),
    ('(0.001500) vcan0 1000#00',
     'not a candump -L line: identifier must have 3 (11-bit) or 8 (29-bit) hex digits'),
    ('(0.001500) vcan0 100#001', 'not a candump -L line: data bytes must be pairs of hex'),
    ('(0.001500) vcan0 100#001122334455667788',
     'not a candump -L line: more than 8 data bytes in a classic CAN frame'),
    ('(0.000500) vcan0 100#00', "timestamp before the previous line's"),
])
def test_malformed_log_lines_are_data_errors(work, tmp_path, line, message):
    lines = [f.line() for f in work['frames'][:8]]
    lines.insert(4, line)                   # line 5, between the rows at 1 and 2 ms
    log_in = tmp_path / 'bad.log'
    log_out = tmp_path / 'bad.out.log'
    log_in.write_text('\n'.join(lines) + '\n')
    result = run_sim('--adc-replay', work['session'], '--can-in', log_in, '--can-out', log_out)
    if message is None:
        assert result.returncode == 0, result.stderr
        return
    assert result.returncode == 1
    assert f'{log_in}:5: {message}' in result.stderr
    assert os.listdir(tmp_path) == ['bad.log']


def test_missing_inputs_are_data_errors(work, tmp_path):
    result = run_sim('--adc-replay', work['session'], '--can-in', tmp_path / 'none.log',
                     '--can-out', tmp_path / 'out.log')
    assert result.returncode == 1 and 'none.log: No such file or directory' in result.stderr
    session = tmp_path / 'si-only.csv'
    session.write_text('t,wrist_x\n0,0\n')
    result = run_sim('--adc-replay', session, '--can-in', work['robot'],
                     '--can-out', tmp_path / 'out.log')
    assert result.returncode == 1 and "missing columns 'wrist_y'" in result.stderr
    assert os.listdir(tmp_path) == ['si-only.csv']


def test_robot_log_interface_name_carries_over(work, tmp_path):
    robot = tmp_path / 'can1.log'
    result = subprocess.run([os.path.join(REPO, '.venv', 'bin', 'python'), '-m',
                             'armpose.candump', 'robot-log', '--session', str(work['session']),
                             '--output', str(robot), '--interface', 'can1'],
                            env=PYTHON_ENV, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert f'{ROWS} hand poses, {2 * ROWS} frames' in result.stderr
    frames = candump.read_log(robot)
    assert [f._replace(interface='vcan0') for f in frames] == work['frames']
    out = tmp_path / 'out.log'
    result = run_sim('--adc-replay', work['session'], '--can-in', robot, '--can-out', out,
                     '--quiet')
    assert result.returncode == 0, result.stderr
    assert {f.interface for f in candump.read_log(out)} == {'can1'}


def test_robot_log_encodes_the_session(work, db):
    frames, columns = work['frames'], work['columns']
    assert len(frames) == 2 * ROWS
    for i in (0, 1, 17, ROWS - 1):
        wrist, hand = frames[2 * i], frames[2 * i + 1]
        assert (wrist.can_id, hand.can_id) == (0x100, 0x101)
        assert wrist.time_us == hand.time_us == candump.time_us(columns['t'][i])
        assert candump.crc_ok(wrist) and candump.crc_ok(hand)
        assert candump.counter_of(wrist.data) == candump.counter_of(hand.data) == i % 16
        w = db.decode_message(0x100, wrist.data)
        assert w['WristX'] == pytest.approx(columns['wrist_x'][i], abs=2.5e-5 + 1e-12)
        q = db.decode_message(0x101, hand.data)
        sign = 1 if columns['hand_q0'][i] >= 0 else -1
        assert q['HandQ2'] == pytest.approx(sign * columns['hand_q2'][i],
                                            abs=0.5 / 32767 + 1e-9)


def test_a_gap_in_the_session_trips_the_virtual_watchdog(work, tmp_path):
    """The loop kicks the watchdog once per frame; 1.5 s without a frame is beyond its
    1000 ms: reported and counted against virtual time, and the run goes on."""
    columns = dict(work['columns'])
    columns['t'] = np.where(np.arange(ROWS) >= 1000, columns['t'] + 1.5, columns['t'])
    session = tmp_path / 'gap.csv'
    session_io.write_session(session, columns, work['columns'].comments)
    robot = tmp_path / 'gap.log'
    candump.write_log(robot, candump.robot_frames(session))
    result = run_sim('--adc-replay', session, '--can-in', robot, '--can-out',
                     tmp_path / 'out.log')
    assert result.returncode == 0, result.stderr
    assert ('armpose-sim: watchdog: no kick for 1.501 s of virtual time (timeout 1000 ms) '
            'at t=2.500000 s: the board would have reset') in result.stderr.splitlines()
    s = summary(result.stderr)
    assert s['board']['watchdog_timeouts'] == '1'
    assert s['app']['frames'] == str(ROWS)
