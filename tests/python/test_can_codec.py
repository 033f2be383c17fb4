"""The C codec (generated C + firmware/can/ layer, through build/host-san/can-codec-tool)
against cantools (Python) on the same DBC, in both directions, for every signal of every
message: range edges, just past them (which the C range checks must refuse), random values,
and the hand-written layer's own checks (hand pose pairing and quaternion norm, request
screening, posture and status encoders).

Also holds the DBC to the protocol's conventions that the C guard relies on (8 bytes,
Intel, Counter in bits 48..51, Crc in byte 7, 11-bit identifiers) and to what a DBC of
this project must document (cycle times, units, comments, value tables)."""
import math
import os
import pathlib
import random
import struct
import subprocess

import cantools
import pytest
from crccheck.crc import Crc8SaeJ1850

ROOT = pathlib.Path(__file__).resolve().parents[2]
DBC = ROOT / 'firmware/can/armpose.dbc'
TOOL = pathlib.Path(os.environ.get('CAN_CODEC_TOOL', ROOT / 'build/host-san/can-codec-tool'))
FULL = 32767 ** 2
QUAT_TOLERANCE = 56755      # ceil(32767 sqrt(3) + 3/4), hand_pose_link.h
RANDOM_VECTORS = 40


# --- Python reference of the protocol's end-to-end protection --------------------------

def crc8(data):
    """CRC-8 SAE J1850, bitwise, written from the definition."""
    crc = 0xff
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1d) & 0xff if crc & 0x80 else (crc << 1) & 0xff
    return crc ^ 0xff


def frame_crc(frame_id, data):
    return crc8(bytes([(frame_id >> 8) & 0x07, frame_id & 0xff]) + bytes(data[:7]))


def page_of(message, names):
    """The multiplexer value that selects these signals (0 when none is multiplexed)."""
    for name in names:
        ids = message.get_signal_by_name(name).multiplexer_ids
        if ids:
            return ids[0]
    return 0


def frame_signals(message, page=0):
    """The signals one frame carries: all of them, or those of one page."""
    return [s for s in message.signals if not s.multiplexer_ids or page in s.multiplexer_ids]


def multiplexer(message):
    return next(s for s in message.signals if s.is_multiplexer)


def sealed(message, values, scaling=True, strict=True):
    """cantools' encoding of values (missing signals 0), Crc computed."""
    if message.is_multiplexed():
        page = values.get(multiplexer(message).name, page_of(message, values))
        full = {s.name: 0 for s in frame_signals(message, page)}
        full[multiplexer(message).name] = page
    else:
        full = {s.name: 0 for s in message.signals}
    full.update(values)
    full['Crc'] = 0
    data = bytearray(message.encode(full, scaling=scaling, strict=strict))
    data[7] = frame_crc(message.frame_id, data)
    return bytes(data)


# --- Fixtures ------------------------------------------------------------------------------

@pytest.fixture(scope='module')
def db():
    return cantools.database.load_file(str(DBC), strict=True)


class Tool:
    def __init__(self, path):
        self.path = path

    def run(self, commands):
        result = subprocess.run([str(self.path)], input=''.join(c + '\n' for c in commands),
                                capture_output=True, text=True, timeout=120)
        assert result.returncode == 0, result.stderr[-3000:]
        lines = result.stdout.splitlines()
        assert len(lines) == len(commands), result.stdout[-3000:]
        return lines


@pytest.fixture(scope='module')
def tool():
    """The sanitized tool that `make test` builds (built here when run alone)."""
    if not TOOL.exists():
        subprocess.run(['make', '--no-print-directory', '-C', str(ROOT),
                        str(TOOL.relative_to(ROOT))], check=True, capture_output=True)
    return Tool(TOOL)


# --- Helpers -------------------------------------------------------------------------------

def raw_type_limits(signal):
    if signal.is_signed:
        return -(1 << (signal.length - 1)), (1 << (signal.length - 1)) - 1
    return 0, (1 << signal.length) - 1


def raw_range(signal):
    """The raw values within the signal's DBC range."""
    low, high = raw_type_limits(signal)
    if signal.minimum is not None:
        low = max(low, round(signal.scaled_to_raw(signal.minimum)))
    if signal.maximum is not None:
        high = min(high, round(signal.scaled_to_raw(signal.maximum)))
    return low, high


def physical(signal, raw):
    return raw * signal.scale + signal.offset


def float32(value):
    return struct.unpack('<f', struct.pack('<f', value))[0]


def parse_frames(line):
    """'frame ID DATA' or 'frames N ID DATA ...' -> (changed, [(id, bytes)])."""
    words = line.split()
    assert words[0] in ('frame', 'frames'), line
    changed = int(words[1]) if words[0] == 'frames' else 0
    pairs = words[2:] if words[0] == 'frames' else words[1:]
    return changed, [(int(pairs[i], 16), bytes.fromhex(pairs[i + 1]))
                     for i in range(0, len(pairs), 2)]


def parse_message(line):
    """'message NAME Sig=value[!] ...' -> (NAME, {Sig: value}, {Sig refused by range})."""
    words = line.split()
    assert words[0] == 'message', line
    values, refused = {}, set()
    for word in words[2:]:
        name, text = word.split('=')
        if text.endswith('!'):
            refused.add(name)
            text = text[:-1]
        values[name] = float(text)
    return words[1], values, refused


def parse_fields(words):
    return dict(word.split('=') for word in words)


def assert_same_physical(signal, c_value, py_value):
    if signal.is_float:
        assert float32(c_value) == float32(py_value) or (
            math.isnan(c_value) and math.isnan(py_value)), (signal.name, c_value, py_value)
        return
    # Far below half an LSB: both sides decoded the same raw value. The C side is float.
    tolerance = 0.01 * abs(signal.scale) + 3e-7 * abs(py_value)
    assert abs(c_value - py_value) <= tolerance, (signal.name, c_value, py_value)


def value_vectors(message, rng):
    """Raw value dicts: every signal at its minimum, at its maximum, at 0 where allowed,
    then random values; Crc left to the seal. A multiplexed message: so for every page."""
    if message.is_multiplexed():
        selector = multiplexer(message).name
        pages = range(int(multiplexer(message).maximum) + 1)
        vectors = []
        for page in pages:
            signals = [s for s in frame_signals(message, page) if s.name != 'Crc']
            for vector in _vectors(signals, rng, 3):
                vector[selector] = page
                vectors.append(vector)
        return vectors
    return _vectors([s for s in message.signals if s.name != 'Crc'], rng, RANDOM_VECTORS)


def _vectors(signals, rng, random_count):
    vectors = []
    for pick in ('min', 'max', 'zero'):
        vector = {}
        for s in signals:
            if s.is_float:
                vector[s.name] = {'min': s.minimum, 'max': s.maximum, 'zero': 0.0}[pick]
            else:
                low, high = raw_range(s)
                vector[s.name] = {'min': low, 'max': high, 'zero': min(max(0, low), high)}[pick]
        vectors.append(vector)
    for _ in range(random_count):
        vector = {}
        for s in signals:
            if s.is_float:
                vector[s.name] = float32(rng.uniform(s.minimum, s.maximum))
            else:
                vector[s.name] = rng.randint(*raw_range(s))
        vectors.append(vector)
    return vectors


def physical_vector(message, raw_vector):
    return {name: (value if message.get_signal_by_name(name).is_float
                   else physical(message.get_signal_by_name(name), value))
            for name, value in raw_vector.items()}


def encode_command(message, values):
    return 'encode ' + message.name + ''.join(f' {k}={v!r}' for k, v in values.items())


def decode_command(frame_id, data):
    return f'decode {frame_id:03X} {data.hex().upper()}'


def link_command(frame_id, data):
    return f'link {frame_id:03X} {data.hex().upper()}'


# --- The DBC ------------------------------------------------------------------------------

def test_dbc_follows_the_protocol_layout(db):
    assert db.dbc.attributes['Baudrate'].value == 1_000_000
    assert {n.name for n in db.nodes} == {'ROBOT', 'ARMPOSE', 'TOOL'}
    assert len(db.messages) == 14
    for message in db.messages:
        assert not message.is_extended_frame and message.frame_id <= 0x7ff
        assert message.length == 8, message.name
        counter = message.get_signal_by_name('Counter')
        crc = message.get_signal_by_name('Crc')
        assert (counter.start, counter.length, counter.is_signed) == (48, 4, False)
        assert (crc.start, crc.length, crc.is_signed) == (56, 8, False)
        # A multiplexed message: each page is a frame layout of its own.
        pages = range(int(multiplexer(message).maximum) + 1) if message.is_multiplexed() \
            else [0]
        for page in pages:
            bits = set()
            for signal in frame_signals(message, page):
                assert signal.byte_order == 'little_endian', (message.name, signal.name)
                span = set(range(signal.start, signal.start + signal.length))
                assert not bits & span, (message.name, signal.name)
                bits |= span
            # Bits 52..55 stay free (sent as 0) in every message.
            assert not bits & set(range(52, 56))


def test_dbc_documents_every_message_and_signal(db):
    assert db.dbc.attributes['BusType'].value == 'CAN'
    for message in db.messages:
        attributes = message.dbc.attributes
        assert 'GenMsgCycleTime' in attributes, message.name
        assert message.comment, message.name
        if attributes['GenMsgCycleTime'].value == 0:
            # An event message: bounded by its least interval, and says so.
            assert attributes['GenMsgDelayTime'].value > 0, message.name
            assert message.comment.startswith('Event message') and \
                'GenMsgDelayTime' in message.comment, message.name
        for signal in message.signals:
            assert signal.comment, (message.name, signal.name)
            assert signal.minimum is not None and signal.maximum is not None
            if signal.scale != 1 and not signal.name.startswith(('HandQ', 'ShoulderQ',
                                                                  'WristQ', 'MountQ',
                                                                  'SdMountQ')):
                assert signal.unit, (message.name, signal.name)
    enums = {('ConfigRequest', 'Operation'), ('ConfigRequest', 'ParameterId'),
             ('ConfigResponse', 'Operation'), ('ConfigResponse', 'ParameterId'),
             ('ConfigResponse', 'Result'), ('PostureAngle7Flags', 'AppState'),
             ('StatusFaults', 'ConfigSource'), ('CalibrationStatus', 'CalibrationState'),
             ('CalibrationStatus', 'Verdict')}
    for message_name, signal_name in enums:
        signal = db.get_message_by_name(message_name).get_signal_by_name(signal_name)
        assert signal.choices, (message_name, signal_name)
        assert max(signal.choices) == signal.maximum
    value = db.get_message_by_name('ConfigRequest').get_signal_by_name('Value')
    assert value.is_float and value.length == 32


def test_dbc_message_table(db):
    expected = {
        0x080: ('ConfigRequest', 'TOOL', 0), 0x081: ('ConfigResponse', 'ARMPOSE', 0),
        0x100: ('HandPoseWrist', 'ROBOT', 1), 0x101: ('HandPoseOrientation', 'ROBOT', 1),
        0x180: ('PostureShoulderQuat', 'ARMPOSE', 10), 0x181: ('PostureWristQuat', 'ARMPOSE', 10),
        0x182: ('PostureAngles123', 'ARMPOSE', 10), 0x183: ('PostureAngles456', 'ARMPOSE', 10),
        0x184: ('PostureAngle7Flags', 'ARMPOSE', 10), 0x190: ('StatusBias', 'ARMPOSE', 100),
        0x191: ('StatusCounters', 'ARMPOSE', 100), 0x192: ('StatusFaults', 'ARMPOSE', 100),
        0x1A0: ('CalibrationStatus', 'ARMPOSE', 0), 0x1A1: ('CalibrationResult', 'ARMPOSE', 0),
    }
    for message in db.messages:
        name, sender, cycle = expected[message.frame_id]
        assert message.name == name and message.senders == [sender]
        assert message.dbc.attributes['GenMsgCycleTime'].value == cycle
    wrist = db.get_message_by_name('HandPoseWrist').get_signal_by_name('WristX')
    assert (wrist.scale, wrist.unit, wrist.is_signed) == (5e-05, 'm', True)
    q = db.get_message_by_name('HandPoseOrientation').get_signal_by_name('HandQ1')
    assert q.scale == 1 / 32767
    theta = db.get_message_by_name('PostureAngles123').get_signal_by_name('Theta1')
    assert (theta.scale, theta.unit) == (0.01, 'deg')
    bias = db.get_message_by_name('StatusBias').get_signal_by_name('GyroBiasX')
    assert (bias.scale, bias.unit) == (1e-05, 'rad/s')


# --- CRC --------------------------------------------------------------------------------

def test_python_crc_is_j1850():
    assert crc8(b'123456789') == 0x4b
    rng = random.Random(3)
    for _ in range(200):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 12)))
        assert crc8(data) == Crc8SaeJ1850.calc(data)


# --- Every signal, both directions -------------------------------------------------------

def test_c_encodes_what_cantools_encodes(db, tool):
    rng = random.Random(1)
    commands, expected = [], []
    for message in db.messages:
        for raw_vector in value_vectors(message, rng):
            values = physical_vector(message, raw_vector)
            commands.append(encode_command(message, values))
            expected.append((message, values, sealed(message, values)))
    for line, (message, values, data) in zip(tool.run(commands), expected):
        _, [(frame_id, c_data)] = parse_frames(line)
        assert frame_id == message.frame_id
        assert c_data == data, (message.name, values, c_data.hex(), data.hex())
        decoded = message.decode(c_data, decode_choices=False)
        for name, value in values.items():
            assert_same_physical(message.get_signal_by_name(name), decoded[name], value)
        assert decoded['Crc'] == frame_crc(message.frame_id, c_data)


def test_c_decodes_what_cantools_encodes(db, tool):
    rng = random.Random(2)
    commands, expected = [], []
    for message in db.messages:
        for raw_vector in value_vectors(message, rng):
            data = sealed(message, physical_vector(message, raw_vector))
            commands.append(decode_command(message.frame_id, data))
            expected.append((message, message.decode(data, decode_choices=False)))
    for line, (message, decoded) in zip(tool.run(commands), expected):
        name, values, refused = parse_message(line)
        assert name == message.name
        if message.is_multiplexed():
            # The C side prints every signal; only the page's are unpacked.
            assert set(decoded) <= set(values)
            assert not refused & set(decoded), (message.name, refused)
        else:
            assert not refused, (message.name, refused)
            assert set(values) == set(decoded)
        for name, value in decoded.items():
            assert_same_physical(message.get_signal_by_name(name), values[name], value)


def just_outside(signal):
    """(raw, physical) values just past each end of the DBC range that the raw type can
    still carry."""
    if signal.is_float:
        return [(v, v) for v in (_next_float32_down(signal.minimum),
                                 _next_float32_up(signal.maximum))]
    low, high = raw_range(signal)
    type_low, type_high = raw_type_limits(signal)
    outside = []
    if low > type_low:
        outside.append((low - 1, physical(signal, low - 1)))
    if high < type_high:
        outside.append((high + 1, physical(signal, high + 1)))
    return outside


def _next_float32_up(value):
    bits = struct.unpack('<I', struct.pack('<f', value))[0]
    return struct.unpack('<f', struct.pack('<I', bits + 1))[0]


def _next_float32_down(value):
    """The float32 after value towards -infinity (value nonzero)."""
    return -_next_float32_up(-value)


def test_range_edges(db, tool):
    """Just past the range: cantools (not strict) encodes it, the C range check refuses it
    on decode and the C encoder refuses the physical value."""
    commands, expected, checked = [], [], set()
    for message in db.messages:
        for signal in message.signals:
            if signal.is_multiplexer:
                continue            # no frame has a page past the last to carry
            for raw, value in just_outside(signal):
                checked.add((message.name, signal.name))
                if signal.is_float:
                    data = sealed(message, {signal.name: value}, strict=False)
                else:
                    data = sealed(message, {signal.name: raw}, scaling=False, strict=False)
                commands.append(decode_command(message.frame_id, data))
                expected.append(('decode', message, signal, value))
                commands.append(encode_command(message, {signal.name: value}))
                expected.append(('encode', message, signal, value))
    for line, (kind, message, signal, value) in zip(tool.run(commands), expected):
        if kind == 'decode':
            name, values, refused = parse_message(line)
            if message.is_multiplexed():        # the other pages' fields are not unpacked
                page = page_of(message, [signal.name])
                refused &= {s.name for s in frame_signals(message, page)}
            assert refused == {signal.name}, (message.name, signal.name, line)
            assert_same_physical(signal, values[signal.name], value)
        else:
            assert line == f'error out_of_range {signal.name}', (message.name, line)
    # Every signal narrower than its raw type has been tried: positions and quaternion
    # components (-32768), angles and bias, the enums, Value.
    for name in [('HandPoseWrist', 'WristX'), ('HandPoseOrientation', 'HandQ3'),
                 ('PostureAngles456', 'Theta6'), ('StatusBias', 'GyroBiasZ'),
                 ('ConfigRequest', 'Operation'), ('ConfigRequest', 'ParameterId'),
                 ('ConfigRequest', 'Value'), ('ConfigResponse', 'Result'),
                 ('PostureAngle7Flags', 'AppState')]:
        assert name in checked


def test_c_rejects_bad_frames(db, tool):
    message = db.get_message_by_name('PostureAngles123')
    data = sealed(message, {'Theta1': 12.34, 'Counter': 3})
    bad_crc = bytearray(data)
    bad_crc[7] ^= 0x01
    bad_payload = bytearray(data)
    bad_payload[2] ^= 0x20
    lines = tool.run([decode_command(0x182, bytes(bad_crc)),
                      decode_command(0x182, bytes(bad_payload)),
                      decode_command(0x182, data[:7]),
                      decode_command(0x183, data),     # sealed for 0x182
                      decode_command(0x1ff, data),
                      decode_command(0x182, data)])
    assert lines[:5] == ['reject bad_crc', 'reject bad_crc', 'reject bad_dlc', 'reject bad_crc',
                         'reject unknown_id']
    assert lines[5].startswith('message PostureAngles123 Theta1=12.3400002 ')


# --- The receiving links ----------------------------------------------------------------

def expected_hand(r1, r2, r3):
    s = r1 * r1 + r2 * r2 + r3 * r3
    if s <= FULL:
        return (math.sqrt(FULL - s) / 32767, r1 / 32767, r2 / 32767, r3 / 32767)
    n = math.sqrt(s)
    return (0.0, r1 / n, r2 / n, r3 / n)


def parse_pose(line):
    words = line.split()
    assert words[0] == 'pose', line
    fields = parse_fields(words[1:])
    return (int(fields['counter']), [float(v) for v in fields['wrist'].split(',')],
            [float(v) for v in fields['hand'].split(',')])


def test_hand_pose_link_pairs_cantools_frames(db, tool):
    wrist_msg = db.get_message_by_name('HandPoseWrist')
    orientation_msg = db.get_message_by_name('HandPoseOrientation')
    rng = random.Random(4)
    commands, expected = [], []
    for i in range(300):
        counter = i % 16
        w = [rng.randint(-32767, 32767) for _ in range(3)]
        # A random unit quaternion with q0 >= 0, rounded as a robot would send it.
        q = [rng.gauss(0, 1) for _ in range(4)]
        n = math.sqrt(sum(c * c for c in q))
        q = [c / n * (1 if q[0] >= 0 else -1) for c in q]
        r = [round(32767 * c) for c in q[1:]]
        if i % 50 == 0:
            r = [32767, 0, 0] if i % 100 == 0 else [32764, 248, 438]   # q0 = 0 cases
        wrist = sealed(wrist_msg, {'WristX': w[0], 'WristY': w[1], 'WristZ': w[2],
                                   'Counter': counter}, scaling=False)
        orientation = sealed(orientation_msg, {'HandQ1': r[0], 'HandQ2': r[1], 'HandQ3': r[2],
                                               'Counter': counter}, scaling=False)
        frames = [(0x100, wrist), (0x101, orientation)]
        if i % 2:
            frames.reverse()   # either order
        commands += [link_command(*f) for f in frames]
        expected.append((counter, [physical(wrist_msg.get_signal_by_name('WristX'), v)
                                   for v in w], expected_hand(*r)))
    lines = tool.run(commands)
    assert lines[0::2] == ['pending'] * len(expected)
    for line, (counter, wrist, hand) in zip(lines[1::2], expected):
        got_counter, got_wrist, got_hand = parse_pose(line)
        assert got_counter == counter
        for a, b in zip(got_wrist, wrist):
            assert abs(a - b) <= 2.5e-7    # 2 ulp of a float near 1.6 m
        for a, b in zip(got_hand, hand):
            assert abs(a - b) <= 2e-7
        assert abs(sum(c * c for c in got_hand) - 1) <= 1e-6


def test_hand_pose_link_rejects(db, tool):
    wrist_msg = db.get_message_by_name('HandPoseWrist')
    orientation_msg = db.get_message_by_name('HandPoseOrientation')

    def wrist(counter, x=0):
        return link_command(0x100, sealed(wrist_msg, {'WristX': x, 'Counter': counter},
                                          scaling=False, strict=False))

    def orientation(counter, r=(0, 0, 0)):
        return link_command(0x101, sealed(orientation_msg, {'HandQ1': r[0], 'HandQ2': r[1],
                                                            'HandQ3': r[2], 'Counter': counter},
                                          scaling=False, strict=False))

    corrupted = bytearray(sealed(wrist_msg, {'WristX': 5, 'Counter': 1}, scaling=False))
    corrupted[0] ^= 0x01
    commands = [
        wrist(1), wrist(2),                        # the first loses its partner
        orientation(2),                            # pairs with the second
        orientation(3), orientation(4), wrist(4),  # an orientation orphan, then a pose
        wrist(4),                                  # repeated
        link_command(0x100, bytes(corrupted)),
        link_command(0x100, sealed(wrist_msg, {'Counter': 5}, scaling=False)[:6]),
        wrist(5, x=-32768),                        # just outside the range
        orientation(5, (32764, 145, 482)),         # |q_v|^2 just past the rounding bound
        orientation(6, (32764, 248, 438)),         # on the bound: a rotation, q0 = 0
        wrist(6),
        wrist(14), orientation(14),                # 8 steps on: from the past, both
        wrist(15), orientation(15),                # ... and resynchronised by it
        link_command(0x102, sealed(wrist_msg, {'Counter': 0}, scaling=False)),
    ]
    lines = tool.run(['link-reset'] + commands)[1:]
    assert lines[0] == 'pending'
    assert lines[1] == 'pending orphan'
    assert lines[2].startswith('pose counter=2 ')
    assert lines[3:5] == ['pending', 'pending orphan']
    assert lines[5].startswith('pose counter=4 ')
    assert lines[6:11] == ['reject counter_repeated', 'reject bad_crc', 'reject bad_dlc',
                           'reject out_of_range', 'reject out_of_range']
    assert lines[11] == 'pending'
    _, _, hand = parse_pose(lines[12])
    assert hand[0] == 0.0 and abs(sum(c * c for c in hand) - 1) <= 1e-6
    assert lines[13:15] == ['reject counter_jump'] * 2
    assert lines[15] == 'pending'
    assert lines[16].startswith('pose counter=15 ')
    assert lines[17] == 'reject unknown_id'


def test_config_link_screens_cantools_requests(db, tool):
    request = db.get_message_by_name('ConfigRequest')
    cases = [  # (operation, parameter, value, expected result)
        (0, 5, 0.0, 0), (1, 1, 0.31, 0), (1, 8, 60000.0, 0), (1, 7, 0.0, 0),
        (1, 7, _next_float32_up(60000.0), 2), (1, 2, -0.5, 2), (1, 2, math.nan, 2),
        (1, 2, math.inf, 2), (0, 0, 0.0, 1), (0, 21, 0.0, 1), (1, 200, 1.0, 1),
        (0, 9, 0.0, 0), (1, 10, -0.5, 0), (1, 20, -60000.0, 0),
        (1, 20, _next_float32_down(-60000.0), 2),
        (2, 0, 0.0, 0), (3, 0, 0.0, 0), (4, 0, 0.0, 0), (5, 0, 60.0, 0), (6, 0, 0.0, 0),
        (7, 0, 0.0, 0), (8, 3, -1.0, 0), (9, 0, 0.0, 5), (15, 1, 1.0, 5),
    ]
    commands = ['link-reset']
    for counter, (op, param, value, _) in enumerate(cases):
        commands.append(link_command(0x080, sealed(request, {
            'Operation': op, 'ParameterId': param, 'Value': value, 'Counter': counter % 16},
            strict=False)))
    commands.append(commands[-1])   # a duplicate
    lines = tool.run(commands)[1:]
    for line, (counter, (op, param, value, result)) in zip(lines, enumerate(cases)):
        words = line.split()
        assert words[0] == 'config', line
        fields = parse_fields(words[1:])
        assert int(fields['op']) == op and int(fields['param']) == param
        assert int(fields['counter']) == counter % 16 and int(fields['result']) == result, line
        got = float(fields['value'])
        assert (math.isnan(got) and math.isnan(value)) or float32(got) == float32(value)
    assert lines[-1] == 'reject counter_repeated'


# --- The publishing encoders -------------------------------------------------------------

def posture_command(counter, qs, qw, theta, flags, state):
    join = ','.join
    return (f'posture counter={counter} qs={join(map(repr, qs))} qw={join(map(repr, qw))} '
            f'theta={join(map(repr, theta))} flags={flags} state={state}')


def random_unit_quat(rng):
    q = [rng.gauss(0, 1) for _ in range(4)]
    n = math.sqrt(sum(c * c for c in q))
    return [float32(c / n) for c in q]


def test_posture_frames_decode_in_cantools(db, tool):
    rng = random.Random(5)
    names = ['PostureShoulderQuat', 'PostureWristQuat', 'PostureAngles123', 'PostureAngles456',
             'PostureAngle7Flags']
    messages = [db.get_message_by_name(n) for n in names]
    samples = []
    for i in range(300):
        qs, qw = random_unit_quat(rng), random_unit_quat(rng)
        theta = [float32(rng.uniform(-math.pi, math.pi)) for _ in range(7)]
        samples.append((i % 16, qs, qw, theta, rng.randrange(1 << 10), rng.randrange(5)))
    lines = tool.run([posture_command(*s) for s in samples])
    half_lsb_q = 0.5 / 32767 + 1e-7
    for line, (counter, qs, qw, theta, flags, state) in zip(lines, samples):
        changed, frames = parse_frames(line)
        assert changed == 0
        assert [f[0] for f in frames] == [m.frame_id for m in messages]
        decoded = {}
        for message, (frame_id, data) in zip(messages, frames):
            assert data[7] == frame_crc(frame_id, data)
            values = message.decode(data, decode_choices=False)
            assert values['Counter'] == counter   # one counter for the five frames
            decoded.update({f'{message.name}.{k}': v for k, v in values.items()})
        for prefix, msg_prefix, q in (('Shoulder', 'PostureShoulderQuat', qs),
                                      ('Wrist', 'PostureWristQuat', qw)):
            sign = -1 if q[0] < 0 else 1
            sent = [decoded[f'{msg_prefix}.{prefix}Q{k}'] for k in (1, 2, 3)]
            for got, want in zip(sent, q[1:]):
                assert abs(got - sign * want) <= half_lsb_q
            # The receiver's q0 >= 0 rebuilds the rotation: 1 - |q_v|^2 is q0^2 within the
            # rounding of three components (2 sqrt(3) / 2 / 32767 < 1e-4).
            assert abs((1 - sum(c * c for c in sent)) - q[0] ** 2) <= 1e-4
        angle_names = [f'PostureAngles123.Theta{k}' for k in (1, 2, 3)] + \
            [f'PostureAngles456.Theta{k}' for k in (4, 5, 6)] + ['PostureAngle7Flags.Theta7']
        for name, want in zip(angle_names, theta):
            assert abs(decoded[name] - math.degrees(want)) <= 0.005 + 1e-4
        assert decoded['PostureAngle7Flags.EstimatorFlags'] == flags
        assert decoded['PostureAngle7Flags.AppState'] == state


def test_status_frames_decode_in_cantools(db, tool):
    messages = [db.get_message_by_name(n) for n in ('StatusBias', 'StatusCounters',
                                                    'StatusFaults')]
    cases = [
        dict(counter=0, bias=(0.0, 0.0, 0.0), rejected_can=0, rejected_samples=0, lost_adc=0,
             incomplete=0, frontend=0, stale=0, pose_fault=0, flash=0, error_passive=0,
             bus_off=0),
        dict(counter=7, bias=(0.01234, -0.32767, 0.32767), rejected_can=65535,
             rejected_samples=1234, lost_adc=255, incomplete=17, frontend=0x00a52001, stale=1,
             pose_fault=0, flash=1, error_passive=0, bus_off=1),
        dict(counter=15, bias=(1.0, -1.0, 2e-6), rejected_can=65536, rejected_samples=1 << 31,
             lost_adc=256, incomplete=100000, frontend=0xffffffff, stale=0, pose_fault=1,
             flash=0, error_passive=1, bus_off=0),
    ]

    def command(c):
        words = [f'{k}={",".join(map(repr, v)) if isinstance(v, tuple) else v}'
                 for k, v in c.items()]
        return 'status ' + ' '.join(words)

    lines = tool.run([command(c) for c in cases])
    for line, c in zip(lines, cases):
        changed, frames = parse_frames(line)
        assert changed == (2 if c['counter'] == 15 else 0)
        values = {}
        for message, (frame_id, data) in zip(messages, frames):
            assert frame_id == message.frame_id and data[7] == frame_crc(frame_id, data)
            decoded = message.decode(data, decode_choices=False)
            assert decoded['Counter'] == c['counter']
            values.update(decoded)
        for axis, want in zip('XYZ', c['bias']):
            clipped = max(-0.32767, min(0.32767, want))
            assert abs(values[f'GyroBias{axis}'] - clipped) <= 0.5e-5 + 1e-9
        assert values['RejectedCanFrames'] == min(c['rejected_can'], 65535)
        assert values['RejectedSamples'] == min(c['rejected_samples'], 65535)
        assert values['LostAdcFrames'] == min(c['lost_adc'], 255)
        assert values['IncompletePoses'] == min(c['incomplete'], 255)
        assert values['ChannelFaults'] == c['frontend'] & 0x3fff
        assert values['FrontendStatus'] == (c['frontend'] >> 16) & 0xff
        assert values['StalePose'] == c['stale'] and values['PoseFault'] == c['pose_fault']
        assert values['ConfigSource'] == c['flash']
        assert values['CanErrorPassive'] == c['error_passive']
        assert values['CanBusOffSeen'] == c['bus_off']


def test_config_response_decodes_in_cantools(db, tool):
    message = db.get_message_by_name('ConfigResponse')
    cases = [(1, 5, 0, 250.0, 3), (0, 1, 0, 0.3, 15), (1, 7, 2, 60001.0, 0),
             (12, 77, 5, math.nan, 9), (2, 0, 4, 0.0, 1)]
    lines = tool.run([f'response op={o} param={p} result={r} value={v!r} counter={c}'
                      for o, p, r, v, c in cases])
    for line, (op, param, result, value, counter) in zip(lines, cases):
        _, [(frame_id, data)] = parse_frames(line)
        assert frame_id == 0x081 and data[7] == frame_crc(frame_id, data)
        decoded = message.decode(data, decode_choices=False)
        assert (decoded['Operation'], decoded['ParameterId'], decoded['Result'],
                decoded['Counter']) == (op, param, result, counter)
        assert (math.isnan(value) and math.isnan(decoded['Value'])) or \
            decoded['Value'] == float32(value)


# --- The calibration encoders (firmware/can/calibration_link.h) ---------------------------

def test_calibration_status_decodes_in_cantools(db, tool):
    message = db.get_message_by_name('CalibrationStatus')
    cases = [  # (arguments, expected signals, values changed)
        ('state=1 verdict=0 reasons=0 collected=12.345 target=60 counter=3',
         dict(CalibrationState=1, Verdict=0, Reasons=0, Collected=12.35, Target=60), 0),
        ('state=3 verdict=2 reasons=1033 collected=55.05 target=55 counter=15',
         dict(CalibrationState=3, Verdict=2, Reasons=1033, Collected=55.05, Target=55), 0),
        ('state=9 verdict=7 reasons=65537 collected=1000 target=300 counter=0',
         dict(CalibrationState=3, Verdict=2, Reasons=1, Collected=655.35, Target=255), 4),
        ('state=2 verdict=0 reasons=0 collected=nan target=0 counter=1',
         dict(CalibrationState=2, Collected=0.0), 1),
    ]
    lines = tool.run([f'calibration-status {args}' for args, _, _ in cases])
    for line, (args, expected, changed) in zip(lines, cases):
        got_changed, [(frame_id, data)] = parse_frames(line)
        assert frame_id == 0x1A0 and got_changed == changed, line
        assert data[7] == frame_crc(frame_id, data)
        decoded = message.decode(data, decode_choices=False)
        for name, value in expected.items():
            assert decoded[name] == pytest.approx(value, abs=1e-9), (args, name)
        assert decoded['Counter'] == int(args.split('counter=')[1])


def test_calibration_pages_decode_in_cantools(db, tool):
    """Every page of a result: the values to their signal's resolution, in signal order."""
    message = db.get_message_by_name('CalibrationResult')
    names = [s.name for s in sorted(message.signals, key=lambda s: (
        s.multiplexer_ids[0] if s.multiplexer_ids else -1, s.start))
        if s.multiplexer_ids and s.multiplexer_ids[0] < 19]
    rng = random.Random(11)
    values = [0.30191, 0.32382, 0.01527, -0.06038, 0.04188, 0.999994, -0.00223, 0.001962,
              0.001404, -0.03224, -0.00762, -0.13531, -0.04985, -0.01212, -0.25531, 0.02979,
              -0.00342, 0.01476, 0.00046]
    deviations = [float32(rng.uniform(0, 1e-3)) for _ in values]
    both = values + deviations
    join = ','.join
    common = (f'values={join(map(repr, values))} sd={join(map(repr, deviations))} '
              'samples=55050 windows=1101 iterations=23 residual=0.000151')
    lines = tool.run([f'calibration-page page={page} counter={page % 16} {common}'
                      for page in range(21)] +
                     [f'calibration-page page=0 counter=0 values={join(["1e6"] * 19)}',
                      f'calibration-page page=9 counter=1 values={join(["nan"] * 19)} '
                      f'sd={join(["nan"] * 19)}'])
    seen = {}
    for page, line in enumerate(lines[:21]):
        changed, [(frame_id, data)] = parse_frames(line)
        assert frame_id == 0x1A1 and changed == 0 and data[7] == frame_crc(frame_id, data)
        decoded = message.decode(data, decode_choices=False)
        assert decoded['Page'] == page and decoded['Counter'] == page % 16
        seen.update(decoded)
    # Signal order is the order of the values, then of the deviations: two per page.
    assert [n for n in names if not n.startswith('Sd')] == [
        'UpperArm', 'Forearm', 'ShoulderX', 'ShoulderY', 'ShoulderZ', 'MountQ0', 'MountQ1',
        'MountQ2', 'MountQ3', 'AccelAX', 'AccelAY', 'AccelAZ', 'AccelBX', 'AccelBY', 'AccelBZ',
        'GyroBiasX', 'GyroBiasY', 'GyroBiasZ', 'TimeOffset']
    for name, value in zip(names, both):
        scale = message.get_signal_by_name(name).scale
        assert abs(seen[name] - value) <= 0.5 * scale + 1e-9, name
    # The asked resolutions: lengths and positions 0.01 mm, quaternions 2e-6, bias 1e-5.
    assert message.get_signal_by_name('ShoulderX').scale == 1e-05
    assert message.get_signal_by_name('MountQ2').scale == 2e-06
    assert message.get_signal_by_name('GyroBiasZ').scale == 1e-05
    assert (seen['SamplesUsed'], seen['WindowsUsed'], seen['Iterations']) == (55050, 1101, 23)
    assert seen['Residual'] == pytest.approx(0.000151, abs=1e-6)
    # Out of range: the limit, counted; not finite: 0, counted.
    changed, [(_, data)] = parse_frames(lines[21])
    assert changed == 2
    decoded = message.decode(data, decode_choices=False)
    assert decoded['UpperArm'] == pytest.approx(5.24287) == decoded['Forearm']
    changed, [(_, data)] = parse_frames(lines[22])
    assert changed == 2
    decoded = message.decode(data, decode_choices=False)
    assert decoded['TimeOffset'] == 0 and decoded['SdUpperArm'] == 0
