"""Session files and candump logs of the armpose CAN protocol (firmware/can/armpose.dbc).

    python -m armpose.candump robot-log --session S.csv --output ROBOT.log [--interface vcan0]
    python -m armpose.candump posture --log OUT.log --output POSTURE.csv

robot-log: what the robot sends for a session, as a log: per row HandPoseWrist (0x100) then
HandPoseOrientation (0x101), the frames armpose.robot_sim puts on a bus (its wrist_x..z,
hand q1..q3 with q0 >= 0, one alive counter per pose from 0, CRC-8 SAE J1850; a row without
a finite pose is skipped), both at the row's t rounded to the microsecond exactly as
armpose-sim rounds it (replay/replay_frame.h). The log is what `candump -L` writes and
`canplayer -I` replays at its recorded rate: lines `(SEC.USEC) IFACE ID#DATA`.

posture: the board's posture samples in a log (PostureShoulderQuat .. PostureAngle7Flags,
0x180..0x184): frames with a bad CRC or length are dropped, the others grouped by counter in
log order into samples (armpose.can_protocol's assembler); a sample lacking one of its five
frames is dropped. The CSV has one row per complete sample:
    t,counter,qs0,qs1,qs2,qs3,qw0,qw1,qw2,qw3,theta1,...,theta7,flags,app_state
t (s, 6 decimals) of the sample's last frame; qs (upper arm in base) and qw (hand in
forearm) with q0 >= 0 rebuilt from the three sent components; theta in rad (the frames carry
0.01 deg); flags the estimator's status word; app_state the board's state (4 = fault).
What was dropped is counted on standard error.

The functions below are the library the tests use: read_log/write_log, robot_frames,
config_request, board_hand_pose, decode_posture, decode_status.
"""
import argparse
import decimal
import math
import re
import sys
from typing import NamedTuple

import numpy as np

from armpose import can_protocol as P, robot_sim

HAND_POSE_WRIST_ID = 0x100
HAND_POSE_ORIENTATION_ID = 0x101
CONFIG_REQUEST_ID = 0x080
CONFIG_RESPONSE_ID = 0x081
POSTURE_IDS = (0x180, 0x181, 0x182, 0x183, 0x184)
STATUS_IDS = (0x190, 0x191, 0x192)
BOARD_IDS = (CONFIG_RESPONSE_ID,) + POSTURE_IDS + STATUS_IDS
ERROR_FLAG = 0x20000000
POSE_COLUMNS = robot_sim.POSE_COLUMNS
POSTURE_CSV_COLUMNS = (['t', 'counter'] + [f'qs{i}' for i in range(4)]
                       + [f'qw{i}' for i in range(4)] + [f'theta{i}' for i in range(1, 8)]
                       + ['flags', 'app_state'])

_LINE = re.compile(r'\((\d{1,12})\.(\d{6})\) (\S{1,15}) ([0-9A-Fa-f]+)#(\S*)'
                   r'(?: [RT])?\s*')


class Frame(NamedTuple):
    time_us: int
    interface: str
    can_id: int             # without flags; for an error frame, its error class
    data: bytes
    kind: str = 'data'      # data (11-bit), extended, remote, fd, error

    def line(self):
        """The frame as candump -L writes it."""
        seconds, micro = divmod(self.time_us, 1_000_000)
        head = f'({seconds}.{micro:06d}) {self.interface} '
        if self.kind == 'data':
            return head + f'{self.can_id:03X}#{self.data.hex().upper()}'
        if self.kind == 'extended':
            return head + f'{self.can_id:08X}#{self.data.hex().upper()}'
        if self.kind == 'error':
            return head + f'{self.can_id | ERROR_FLAG:08X}#{self.data.hex().upper()}'
        raise ValueError(f'cannot write a {self.kind} frame')


# --- End-to-end protection (can_protocol.py, from the DBC) ------------------------------

def crc_ok(frame):
    """An 8-byte frame whose byte 7 is the protocol's CRC of its identifier and bytes 0..6."""
    return (frame.kind == 'data' and len(frame.data) == 8
            and frame.data[7] == P.frame_crc(frame.can_id, frame.data))


counter_of = P.counter_of
frame_crc = P.frame_crc


# --- Logs --------------------------------------------------------------------------------

def parse_line(text):
    """One candump -L line as a Frame; ValueError if it is not one."""
    match = _LINE.fullmatch(text)
    if not match:
        raise ValueError(f'not a candump -L line: {text!r}')
    seconds, micro, interface, ident, payload = match.groups()
    time_us = int(seconds) * 1_000_000 + int(micro)
    value = int(ident, 16)
    if len(ident) == 3:
        kind = 'data'
    elif len(ident) == 8:
        kind = 'error' if value & ERROR_FLAG else 'extended'
        value &= ~ERROR_FLAG
    else:
        raise ValueError(f'identifier must have 3 or 8 hex digits: {text!r}')
    if payload.startswith('#'):
        return Frame(time_us, interface, value, bytes.fromhex(payload[2:].replace('.', '')),
                     'fd')
    if payload[:1] in ('R', 'r'):
        return Frame(time_us, interface, value, b'', 'remote')
    data = bytes.fromhex(payload.replace('.', ''))
    if len(data) > 8:
        raise ValueError(f'more than 8 data bytes: {text!r}')
    return Frame(time_us, interface, value, data, kind)


def read_log(path):
    """Every frame of a candump -L log; lines not starting with '(' are skipped."""
    frames = []
    with open(path, 'r', encoding='ascii') as handle:
        for number, line in enumerate(handle, start=1):
            line = line.rstrip('\r\n')
            if not line.startswith('('):
                continue
            try:
                frames.append(parse_line(line))
            except ValueError as error:
                raise ValueError(f'{path}:{number}: {error}') from None
    return frames


def write_log(path, frames):
    with open(path, 'w', encoding='ascii', newline='\n') as handle:
        for frame in frames:
            handle.write(frame.line() + '\n')


def time_us(t):
    """t (s) in whole microseconds, the exact value rounded half away from zero: the
    simulator's rounding (replay_frame.h), so that frame and log times agree."""
    if not math.isfinite(t) or t < 0:
        raise ValueError(f't must be finite and >= 0, got {t!r}')
    exact = decimal.Decimal(t) * 1_000_000
    return int(exact.quantize(decimal.Decimal(1), rounding=decimal.ROUND_HALF_UP))


# --- Encoding ----------------------------------------------------------------------------

def robot_frames(path, interface='vcan0'):
    """The robot's two hand pose frames per row of the session at `path`, as
    armpose.robot_sim sends them (its load_poses and pose_frames: the same normalisation,
    ranges and skipped rows), each pair at the row's t."""
    t, poses = robot_sim.load_poses(path)
    frames = []
    counter = 0
    for stamp, pose in zip(t, poses):
        if np.isnan(pose[0]):
            continue                # the robot had no pose: nothing sent, Counter unchanged
        time = time_us(float(stamp))
        for frame_id, data in robot_sim.pose_frames(pose, counter):
            frames.append(Frame(time, interface, frame_id, bytes(data)))
        counter = P.next_counter(counter)
    return frames


OPERATIONS = {name: value for value, name in P.choices('ConfigRequest', 'Operation').items()}
PARAMETERS = {name: value for value, name in P.choices('ConfigRequest', 'ParameterId').items()}


def config_request(operation, parameter='None', value=0.0, counter=0, stamp_us=0,
                   interface='vcan0'):
    """A sealed ConfigRequest frame (operation and parameter by their DBC value names)."""
    frame_id, data = P.encode('ConfigRequest', {'Operation': OPERATIONS[operation],
                                                'ParameterId': PARAMETERS[parameter],
                                                'Value': float(value)}, counter)
    return Frame(stamp_us, interface, frame_id, bytes(data))


def board_hand_pose(wrist_frame, orientation_frame):
    """The hand pose as the board decodes it (firmware/can/hand_pose_link.c), in float32
    arithmetic step for step: wrist = raw * 5e-05f; q = (sqrt(32767^2 - |r|^2), r) / 32767
    (past the unit sphere q0 = 0 and r / |r|). Returns (wrist[3], q[4]) as numpy float32,
    the values the application is given."""
    def raw(data):
        return [int.from_bytes(data[k:k + 2], 'little', signed=True) for k in (0, 2, 4)]

    f32 = np.float32
    wrist = np.array([f32(r) * f32(5e-05) for r in raw(wrist_frame.data)], dtype=np.float32)
    r = raw(orientation_frame.data)
    full = 32767 * 32767
    total = sum(v * v for v in r)
    if total <= full:
        w, norm = np.sqrt(f32(full - total)), f32(32767)
    else:
        w, norm = f32(0), np.sqrt(f32(total))
    q = np.array([w / norm] + [f32(v) / norm for v in r], dtype=np.float32)
    return wrist, q


# --- Decoding ----------------------------------------------------------------------------

def _assemble(frames, assembler):
    """Feeds the assembler the frames of its messages that decode; returns (samples,
    counts of frames, bad CRCs or lengths, incomplete groups). A sample's t is the
    time_us of its last frame."""
    samples, counts = [], {'frames': 0, 'bad_crc': 0, 'bad_dlc': 0, 'incomplete': 0}
    ids = {P.message(name).frame_id for name in assembler.names}
    for frame in frames:
        if frame.kind != 'data' or frame.can_id not in ids:
            continue
        counts['frames'] += 1
        try:
            name, signals = P.decode(frame.can_id, frame.data)
        except P.CrcError:
            counts['bad_crc'] += 1
            continue
        except P.DlcError:
            counts['bad_dlc'] += 1
            continue
        sample = assembler.feed(name, signals, frame.time_us)
        if sample is not None:
            samples.append(sample)
    assembler.flush()
    counts['incomplete'] = len(assembler.incomplete)
    return samples, counts


def decode_posture(frames):
    """Complete posture samples as dicts: POSTURE_CSV_COLUMNS (theta in rad), theta1_deg..
    theta7_deg as sent, time_us; and the counts of what was dropped."""
    assembled, counts = _assemble(frames, P.PostureAssembler())
    samples = []
    for a in assembled:
        row = {'time_us': a['t'], 't': a['t'] * 1e-6, 'counter': int(a['counter'])}
        row.update({f'qs{k}': a['Q_s'][k] for k in range(4)})
        row.update({f'qw{k}': a['Q_w'][k] for k in range(4)})
        for i in range(1, 8):
            row[f'theta{i}'] = math.radians(a[f'theta{i}'])
            row[f'theta{i}_deg'] = a[f'theta{i}']
        row['flags'] = a['flags']
        row['app_state'] = a['state']
        samples.append(row)
    return samples, counts


def decode_status(frames):
    """Complete status cycles: dicts of their signals by DBC name, counter, time_us and t;
    and the counts of what was dropped."""
    assembled, counts = _assemble(frames, P.StatusAssembler())
    for a in assembled:
        a['time_us'] = a['t']
        a['t'] = a['t'] * 1e-6
    return assembled, counts


def write_posture_csv(path, samples):
    with open(path, 'w', encoding='ascii', newline='\n') as handle:
        handle.write(','.join(POSTURE_CSV_COLUMNS) + '\n')
        for row in samples:
            fields = [f'{row["time_us"] // 1_000_000}.{row["time_us"] % 1_000_000:06d}',
                      str(row['counter'])]
            fields += [f'{row[name]:.9g}' for name in POSTURE_CSV_COLUMNS[2:-2]]
            fields += [str(row['flags']), str(row['app_state'])]
            handle.write(','.join(fields) + '\n')


# --- Command line ------------------------------------------------------------------------

def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m armpose.candump', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest='command', required=True)
    robot = commands.add_parser('robot-log', help='a session\'s hand poses as a robot log')
    robot.add_argument('--session', required=True, help='session CSV (t, wrist_*, hand_q*)')
    robot.add_argument('--output', required=True, help='candump -L log to write')
    robot.add_argument('--interface', default='vcan0', help='interface name (default vcan0)')
    posture = commands.add_parser('posture', help='the posture samples of a log as CSV')
    posture.add_argument('--log', required=True, help='candump -L log to read')
    posture.add_argument('--output', required=True, help='CSV to write')
    args = parser.parse_args(argv)

    try:
        if args.command == 'robot-log':
            if not re.fullmatch(r'\S{1,15}', args.interface):
                raise ValueError(f'--interface: 1 to 15 characters, no blanks: '
                                 f'{args.interface!r}')
            frames = robot_frames(args.session, args.interface)
            write_log(args.output, frames)
            print(f'{args.output}: {len(frames) // 2} hand poses, {len(frames)} frames',
                  file=sys.stderr)
        else:
            samples, counts = decode_posture(read_log(args.log))
            write_posture_csv(args.output, samples)
            print(f'{args.output}: {len(samples)} posture samples; dropped '
                  f'{counts["bad_crc"]} frames with a bad CRC, {counts["bad_dlc"]} with a bad '
                  f'length, {counts["incomplete"]} incomplete samples', file=sys.stderr)
    except (OSError, ValueError) as error:
        print(f'armpose.candump: {error}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
