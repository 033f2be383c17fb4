"""Play a session's hand pose onto a CAN bus as the rehabilitation robot sends it.

    python -m armpose.robot_sim --session S.csv --channel vcan0 [--interface socketcan]
                                [--rate-scale 1.0] [--loop] [--late-ms 1.0]

Per session row, HandPoseWrist (wrist_x/y/z) then HandPoseOrientation (hand_q1..q3 of the
normalised hand quaternion, sign chosen so that q0 >= 0), both with one Counter that
advances by one per pose sent (a skipped row does not advance it). Rows go out at the session's times t, divided by --rate-scale
(2 plays twice as fast), each at an absolute deadline on the monotonic clock, so lateness
never accumulates. A row whose pose is not finite is skipped (the robot had no pose);
a pose outside the DBC's ranges is an error before anything is sent. --loop repeats the
session, one sample period after its last row, until interrupted; the Counter runs on.

Prints a summary: poses and frames sent, rows skipped, late rows (sent more than --late-ms
after their deadline), the largest lateness and send errors. Exits 1 if a frame could not
be sent.
"""
import argparse
import dataclasses
import sys
import time

import can
import numpy as np

from . import can_protocol as P
from . import session

POSE_COLUMNS = ['t', 'wrist_x', 'wrist_y', 'wrist_z',
                'hand_q0', 'hand_q1', 'hand_q2', 'hand_q3']
WRIST = 'HandPoseWrist'
ORIENTATION = 'HandPoseOrientation'


@dataclasses.dataclass
class Summary:
    poses: int = 0
    frames: int = 0
    skipped: int = 0
    late: int = 0
    max_lateness_s: float = 0.0
    send_errors: int = 0
    loops: int = 0
    elapsed_s: float = 0.0
    interrupted: bool = False

    def line(self, late_s, rate_scale):
        return (f'robot_sim: {self.poses} poses, {self.frames} frames sent in '
                f'{self.elapsed_s:.3f} s (rate-scale {rate_scale:g}, {self.loops} pass(es)'
                f'{", interrupted" if self.interrupted else ""}); {self.skipped} rows skipped '
                f'(pose not finite); {self.late} late (> {late_s * 1e3:g} ms), max lateness '
                f'{self.max_lateness_s * 1e3:.3f} ms; {self.send_errors} send errors')


def _signal_limits(message_name, signal_name):
    signal = P.message(message_name).get_signal_by_name(signal_name)
    return signal.minimum, signal.maximum


def load_poses(path):
    """(t, poses): the session's times and an (n, 6) array of what each row sends: wrist
    x, y, z (m) and hand q1, q2, q3 (normalised, q0 >= 0); NaN for a row whose pose is not
    finite. Raises ValueError for a pose the DBC's ranges cannot carry."""
    columns = session.read_session(path, required=POSE_COLUMNS)
    t = np.asarray(columns['t'], dtype=float)
    if len(t) == 0:
        raise ValueError(f'{path}: no rows')
    bad = np.nonzero(~np.isfinite(t) | (np.diff(t, prepend=-np.inf) <= 0))[0]
    if len(bad):
        raise ValueError(f'{path}:{columns.first_data_line + bad[0]}: t must be finite and '
                         'increasing')
    wrist = np.stack([columns[f'wrist_{a}'] for a in 'xyz'], axis=1)
    hand = np.stack([columns[f'hand_q{i}'] for i in range(4)], axis=1)
    norm = np.linalg.norm(hand, axis=1)
    valid = np.all(np.isfinite(wrist), axis=1) & np.isfinite(norm) & (norm > 0)
    with np.errstate(invalid='ignore', divide='ignore'):
        sign = np.where(hand[:, 0] < 0, -1.0, 1.0)
        vector = np.clip(hand[:, 1:] * (sign / norm)[:, None], -1.0, 1.0)
    low, high = np.array([_signal_limits(WRIST, f'Wrist{a}') for a in 'XYZ']).T
    outside = valid & np.any((wrist < low) | (wrist > high), axis=1)
    if np.any(outside):
        row = int(np.argmax(outside))
        raise ValueError(f'{path}:{columns.first_data_line + row}: cannot send this pose: '
                         f'wrist {wrist[row].tolist()} m outside the DBC range '
                         f'{low.min():g}..{high.max():g} m')
    poses = np.hstack([wrist, vector])
    poses[~valid] = np.nan
    return t, poses


def pose_frames(pose, counter):
    """The HandPoseWrist and HandPoseOrientation frames (id, data) of one pose row."""
    wx, wy, wz, q1, q2, q3 = (float(v) for v in pose)
    return (P.encode(WRIST, {'WristX': wx, 'WristY': wy, 'WristZ': wz}, counter),
            P.encode(ORIENTATION, {'HandQ1': q1, 'HandQ2': q2, 'HandQ3': q3}, counter))


def play(bus, t, poses, rate_scale=1.0, loop=False, late_s=1e-3,
         clock=time.monotonic, sleep=time.sleep):
    """Send the poses of load_poses at their times; returns a Summary. Ctrl-C ends the
    playback (Summary.interrupted)."""
    if not rate_scale > 0:
        raise ValueError(f'rate scale must be > 0, got {rate_scale}')
    offsets = np.asarray(t, dtype=float) - t[0]
    period = float(np.median(np.diff(offsets))) if len(offsets) > 1 else 0.01
    pass_length = offsets[-1] + period
    summary = Summary()
    counter = 0
    start = clock()
    try:
        while True:
            for offset, pose in zip(offsets, poses):
                deadline = start + (summary.loops * pass_length + offset) / rate_scale
                if np.isnan(pose[0]):
                    summary.skipped += 1
                    continue
                messages = [can.Message(arbitration_id=frame_id, data=data,
                                        is_extended_id=False)
                            for frame_id, data in pose_frames(pose, counter)]
                now = clock()
                if deadline > now:
                    sleep(deadline - now)
                lateness = clock() - deadline
                summary.max_lateness_s = max(summary.max_lateness_s, lateness)
                summary.late += lateness > late_s
                for message in messages:
                    try:
                        bus.send(message)
                        summary.frames += 1
                    except can.CanError:
                        summary.send_errors += 1
                summary.poses += 1
                counter = P.next_counter(counter)
            summary.loops += 1
            if not loop:
                break
    except KeyboardInterrupt:
        summary.interrupted = True
    summary.elapsed_s = clock() - start
    return summary


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m armpose.robot_sim',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--session', required=True, help='session CSV (t, wrist_*, hand_q*)')
    P.add_bus_arguments(parser)
    parser.add_argument('--rate-scale', type=float, default=1.0,
                        help='playback speed: 2 plays twice as fast (default 1)')
    parser.add_argument('--loop', action='store_true', help='repeat until interrupted')
    parser.add_argument('--late-ms', type=float, default=1.0,
                        help='a row sent later than this after its deadline is late')
    args = parser.parse_args(argv)
    if not args.rate_scale > 0:
        parser.error('--rate-scale must be > 0')
    try:
        t, poses = load_poses(args.session)
    except (OSError, ValueError) as error:
        print(f'robot_sim: {error}', file=sys.stderr)
        return 2
    with P.open_bus(args.interface, args.channel) as bus:
        summary = play(bus, t, poses, args.rate_scale, args.loop, args.late_ms * 1e-3)
    print(summary.line(args.late_ms * 1e-3, args.rate_scale))
    return 1 if summary.send_errors else 0


if __name__ == '__main__':
    sys.exit(main())
