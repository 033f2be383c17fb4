"""The armpose CAN protocol in Python, from firmware/can/armpose.dbc: seal, encode and
decode single frames, and put the multi-frame posture and status messages back together.

Every frame is 8 bytes with a 4-bit alive Counter in bits 48..51 (byte 6, low nibble) and
a CRC-8 SAE J1850 (poly 0x1D, init 0xFF, final xor 0xFF, not reflected) in byte 7, computed
over the 11-bit identifier as two bytes, high byte first, then data bytes 0..6.

A posture sample is five frames (PostureShoulderQuat .. PostureAngle7Flags, 0x180..0x184)
sharing one Counter; a status cycle is three (StatusBias .. StatusFaults, 0x190..0x192).
Quaternions are sent as q1..q3 of a unit quaternion with q0 >= 0; q0 is rebuilt here.
"""
import collections
import math
import pathlib

import can
import cantools

ROOT = pathlib.Path(__file__).resolve().parents[2]
DBC = ROOT / 'firmware/can/armpose.dbc'
DLC = 8
COUNTER_BYTE = 6
CRC_BYTE = 7
COUNTER_MODULUS = 16
# Signals every message has and encode() fills in itself.
FRAME_SIGNALS = ('Counter', 'Crc')

DATABASE = cantools.database.load_file(str(DBC), strict=True)
_BY_ID = {m.frame_id: m for m in DATABASE.messages}

POSTURE_MESSAGES = tuple(m.name for m in sorted(DATABASE.messages, key=lambda m: m.frame_id)
                         if m.name.startswith('Posture'))
STATUS_MESSAGES = tuple(m.name for m in sorted(DATABASE.messages, key=lambda m: m.frame_id)
                        if m.name.startswith('Status'))
POSTURE_IDS = frozenset(DATABASE.get_message_by_name(n).frame_id for n in POSTURE_MESSAGES)
STATUS_IDS = frozenset(DATABASE.get_message_by_name(n).frame_id for n in STATUS_MESSAGES)


class ProtocolError(ValueError):
    """A frame that does not decode; the subclass says why."""


class UnknownIdError(ProtocolError):
    pass


class DlcError(ProtocolError):
    pass


class CrcError(ProtocolError):
    pass


def crc8(data):
    """CRC-8 SAE J1850 of bytes; crc8(b'123456789') == 0x4B."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def frame_crc(frame_id, data):
    """The Crc of a frame: over the identifier (two bytes, high first) and data[0..6]."""
    if not 0 <= frame_id <= 0x7FF:
        raise ValueError(f'0x{frame_id:X} is not an 11-bit identifier')
    return crc8(bytes([frame_id >> 8, frame_id & 0xFF]) + bytes(data[:CRC_BYTE]))


def seal(frame_id, data7, counter=None):
    """The 8-byte frame: data7 (bytes 0..6; an 8th byte is ignored), the Counter written
    into bits 48..51 when given, and the Crc in byte 7."""
    data = bytearray(data7)
    if len(data) not in (CRC_BYTE, DLC):
        raise ValueError(f'seal needs 7 data bytes, got {len(data)}')
    data = data[:CRC_BYTE]
    if counter is not None:
        if not 0 <= counter < COUNTER_MODULUS:
            raise ValueError(f'counter {counter} is not 0..15')
        data[COUNTER_BYTE] = (data[COUNTER_BYTE] & 0xF0) | counter
    return bytes(data) + bytes([frame_crc(frame_id, data)])


def counter_of(data):
    return data[COUNTER_BYTE] & 0x0F


def next_counter(counter):
    return (counter + 1) % COUNTER_MODULUS


def message(name_or_id):
    """The cantools message by name or frame id."""
    if isinstance(name_or_id, str):
        return DATABASE.get_message_by_name(name_or_id)
    try:
        return _BY_ID[name_or_id]
    except KeyError:
        raise UnknownIdError(f'identifier 0x{name_or_id:03X} is not in {DBC.name}') from None


def choices(message_name, signal_name):
    """A signal's value table as {number: name}."""
    signal = message(message_name).get_signal_by_name(signal_name)
    return {int(value): str(name) for value, name in (signal.choices or {}).items()}


def encode(message_name, signals, counter, strict=True):
    """(frame id, 8 sealed bytes) of a message from its physical signal values.

    `signals` holds every signal but Counter and Crc. strict=False lets values outside their
    DBC range through (cantools still refuses what does not fit the bits)."""
    msg = message(message_name)
    names = {s.name for s in msg.signals}
    if msg.is_multiplexed():
        # Only the signals of the page the multiplexer selects (and those of every page).
        selector = next(s for s in msg.signals if s.is_multiplexer)
        page = signals.get(selector.name)
        names = {s.name for s in msg.signals
                 if not s.multiplexer_ids or page in s.multiplexer_ids}
    given = set(signals)
    reserved = given & set(FRAME_SIGNALS)
    if reserved:
        raise ValueError(f'{message_name}: {", ".join(sorted(reserved))} are set by encode()')
    unknown = given - names
    missing = names - given - set(FRAME_SIGNALS)
    if unknown or missing:
        raise ValueError(f'{message_name}: unknown signal(s) {sorted(unknown)}, '
                         f'missing signal(s) {sorted(missing)}')
    if not 0 <= counter < COUNTER_MODULUS:
        raise ValueError(f'counter {counter} is not 0..15')
    values = dict(signals, Counter=counter, Crc=0)
    data = msg.encode(values, scaling=True, strict=strict)
    return msg.frame_id, seal(msg.frame_id, data)


def decode(frame_id, data):
    """(message name, {signal: physical value}) of a received frame, Counter and Crc
    included. Raises UnknownIdError, DlcError or CrcError (all ProtocolError)."""
    msg = message(frame_id)
    data = bytes(data)
    if len(data) != DLC:
        raise DlcError(f'{msg.name} (0x{frame_id:03X}): {len(data)} data bytes, '
                       f'the protocol sends {DLC}')
    expected = frame_crc(frame_id, data)
    if data[CRC_BYTE] != expected:
        raise CrcError(f'{msg.name} (0x{frame_id:03X}): Crc 0x{data[CRC_BYTE]:02X}, '
                       f'expected 0x{expected:02X}')
    return msg.name, msg.decode(data, decode_choices=False, scaling=True)


def decode_message(msg):
    """decode() of a python-can Message; an extended (29-bit) identifier is unknown."""
    if msg.is_extended_id or msg.is_remote_frame or msg.is_error_frame:
        raise UnknownIdError(f'identifier 0x{msg.arbitration_id:X} (extended, remote or '
                             'error frame) is not an armpose frame')
    return decode(msg.arbitration_id, msg.data)


def unit_quaternion(q1, q2, q3):
    """(q0, q1, q2, q3) with q0 = sqrt(1 - |q_v|^2) >= 0; a vector part that rounding made
    longer than 1 is scaled back to unit length (q0 = 0)."""
    norm2 = q1 * q1 + q2 * q2 + q3 * q3
    if norm2 > 1.0:
        scale = 1.0 / math.sqrt(norm2)
        return (0.0, q1 * scale, q2 * scale, q3 * scale)
    return (math.sqrt(1.0 - norm2), q1, q2, q3)


class CounterTracker:
    """Per-identifier counter history: a step of 0 is a repeat, more than 1 a jump
    (frames lost, or a frame from the past)."""

    def __init__(self):
        self.last = {}
        self.repeated = collections.Counter()
        self.jumps = collections.Counter()
        self.lost = collections.Counter()    # sum of (step - 1) over jumps

    def update(self, frame_id, counter):
        """The step from the previous counter of frame_id, None for the first frame."""
        previous = self.last.get(frame_id)
        self.last[frame_id] = counter
        if previous is None:
            return None
        step = (counter - previous) % COUNTER_MODULUS
        if step == 0:
            self.repeated[frame_id] += 1
        elif step > 1:
            self.jumps[frame_id] += 1
            self.lost[frame_id] += step - 1
        return step

    def problems(self):
        """One line per identifier with repeats or jumps."""
        lines = []
        for frame_id in sorted(set(self.repeated) | set(self.jumps)):
            lines.append(f'0x{frame_id:03X} {message(frame_id).name}: '
                         f'{self.repeated[frame_id]} repeated, {self.jumps[frame_id]} jumps '
                         f'({self.lost[frame_id]} frames missing)')
        return lines


class _Assembler:
    """Groups the frames of one multi-frame message by counter. One group is open at a
    time: a frame of another counter, or a second frame of the same message, closes the
    open group as incomplete (its missing frames were lost) and opens a new one."""

    names = ()

    def __init__(self):
        self.pending_counter = None
        self.pending = {}
        self.complete = 0
        self.incomplete = []        # (counter, missing message names) of dropped groups

    def _drop_pending(self):
        if self.pending:
            missing = tuple(n for n in self.names if n not in self.pending)
            self.incomplete.append((self.pending_counter, missing))
        self.pending = {}
        self.pending_counter = None

    def feed(self, name, signals, t=None):
        """Take a decoded frame; returns the assembled sample once the group is complete,
        else None. Frames of other messages are ignored."""
        if name not in self.names:
            return None
        counter = signals['Counter']
        if self.pending and (counter != self.pending_counter or name in self.pending):
            self._drop_pending()
        self.pending_counter = counter
        self.pending[name] = signals
        if len(self.pending) < len(self.names):
            return None
        sample = self._build(self.pending)
        sample['counter'] = counter
        sample['t'] = t
        self.pending = {}
        self.pending_counter = None
        self.complete += 1
        return sample

    def flush(self):
        """Count an open, incomplete group as dropped (at the end of a recording)."""
        self._drop_pending()

    def _build(self, frames):
        raise NotImplementedError


class PostureAssembler(_Assembler):
    """Posture samples: theta1..theta7 (deg), Q_s and Q_w (q0 >= 0 rebuilt), flags, state,
    counter, t (of the sample's last frame)."""

    names = POSTURE_MESSAGES

    def _build(self, frames):
        shoulder = frames['PostureShoulderQuat']
        wrist = frames['PostureWristQuat']
        merged = {}
        for name in ('PostureAngles123', 'PostureAngles456', 'PostureAngle7Flags'):
            merged.update(frames[name])
        sample = {f'theta{i}': merged[f'Theta{i}'] for i in range(1, 8)}
        sample['Q_s'] = unit_quaternion(*(shoulder[f'ShoulderQ{i}'] for i in (1, 2, 3)))
        sample['Q_w'] = unit_quaternion(*(wrist[f'WristQ{i}'] for i in (1, 2, 3)))
        sample['flags'] = int(merged['EstimatorFlags'])
        sample['state'] = int(merged['AppState'])
        return sample


class StatusAssembler(_Assembler):
    """Status cycles: every signal of the three status frames by its DBC name, counter, t."""

    names = STATUS_MESSAGES

    def _build(self, frames):
        sample = {}
        for name in self.names:
            sample.update({k: v for k, v in frames[name].items() if k not in FRAME_SIGNALS})
        return sample


def open_bus(interface, channel, **kwargs):
    """A python-can bus; `virtual` works in one process (the tests)."""
    return can.Bus(interface=interface, channel=channel, **kwargs)


def add_bus_arguments(parser):
    parser.add_argument('--channel', required=True, help='CAN channel, e.g. vcan0')
    parser.add_argument('--interface', default='socketcan',
                        help='python-can interface (default socketcan; virtual for tests)')
