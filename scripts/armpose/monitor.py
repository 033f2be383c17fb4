"""Watch the board's posture and status frames on a CAN bus.

    python -m armpose.monitor --channel vcan0 [--interface socketcan] [--csv OUT.csv]
                              [--duration S] [--quiet] [--max-lines-per-s 10]
                              [--mcap OUT.mcap] [--foxglove [--port 8765]]
                              [--calibration CAL.json] [--side right|left] [--thorax-yaw DEG]
    python -m armpose.monitor --log ROBOT.log --log BOARD.log [...]   # candump logs instead

Decodes every frame (length and Crc checked), assembles the five posture frames and the
three status frames of one Counter, and prints a line per posture sample (at most
--max-lines-per-s of them, but always on a change of state) and one per status cycle.
--csv records every posture sample: t_rx (s since the monitor started, at the sample's
last frame), counter, state, flags, theta1..theta7 (deg), qs0..qs3, qw0..qw3. Runs for --duration seconds or until Ctrl-C,
then reports what went wrong: Crc and length errors, unknown identifiers, repeated or
jumping counters, incomplete samples. --quiet prints only that report.

--mcap FILE records, and --foxglove serves live on the Foxglove SDK's WebSocket server
(ws://127.0.0.1:PORT, default 8765), the same channels (armpose.recording): the arm's frame
transforms, the robot and clinical joint angles, the robot's measured hand pose, the status
cycles. The transforms need the patient's geometry: --calibration (upper_arm_m, forearm_m,
shoulder_m), else the reference board's. --log reads candump -L logs (several are merged in
time order, the first given winning ties) instead of a bus; times are then the logs'.
"""
import argparse
import collections
import heapq
import sys
import time

import can

from . import can_protocol as P

CSV_COLUMNS = (['t_rx', 'counter', 'state', 'flags']
               + [f'theta{i}' for i in range(1, 8)]
               + [f'qs{i}' for i in range(4)] + [f'qw{i}' for i in range(4)])
FLOAT_FORMAT = '%.9g'
STATE_NAMES = P.choices('PostureAngle7Flags', 'AppState')
# Known frames the monitor does not show: the robot's hand pose and the configuration.
OTHER_IDS = frozenset(m.frame_id for m in P.DATABASE.messages) - P.POSTURE_IDS - P.STATUS_IDS
HAND_POSE_MESSAGES = ('HandPoseWrist', 'HandPoseOrientation')


def csv_row(sample, t_rx):
    values = [t_rx, sample['counter'], sample['state'], sample['flags']]
    values += [sample[f'theta{i}'] for i in range(1, 8)]
    values += list(sample['Q_s']) + list(sample['Q_w'])
    return ','.join('%d' % v if isinstance(v, int) else FLOAT_FORMAT % v for v in values)


def posture_line(sample, t_rx):
    state = STATE_NAMES.get(sample['state'], str(sample['state']))
    thetas = ' '.join(f'{sample[f"theta{i}"]:7.2f}' for i in range(1, 8))
    return (f'{t_rx:9.3f} posture #{sample["counter"]:2d} {state:<14} '
            f'flags=0x{sample["flags"]:04X} theta[deg]={thetas}')


def status_line(sample, t_rx):
    bias = ' '.join(f'{1e3 * sample[f"GyroBias{a}"]:+.2f}' for a in 'XYZ')
    flags = [name for name in ('StalePose', 'PoseFault', 'CanErrorPassive', 'CanBusOffSeen')
             if sample[name]]
    return (f'{t_rx:9.3f} status  #{sample["counter"]:2d} bias[mrad/s]={bias} '
            f'rejected can={sample["RejectedCanFrames"]} samples={sample["RejectedSamples"]} '
            f'lost_adc={sample["LostAdcFrames"]} incomplete_poses={sample["IncompletePoses"]} '
            f'channel_faults=0x{sample["ChannelFaults"]:04X} '
            f'frontend=0x{sample["FrontendStatus"]:02X} '
            f'config={"flash" if sample["ConfigSource"] else "defaults"}'
            + (f' {" ".join(flags)}' if flags else ''))


class Monitor:
    """Frame-by-frame state of a monitoring run; handle() takes python-can Messages."""

    def __init__(self, csv_file=None, out=None, quiet=False, max_lines_per_s=10.0,
                 t0=None, publisher=None, message_time=False):
        self.csv_file = csv_file
        self.out = sys.stdout if out is None else out
        self.quiet = quiet
        self.min_line_interval = 1.0 / max_lines_per_s if max_lines_per_s > 0 else float('inf')
        self.t0 = time.time() if t0 is None else t0
        # A log's frames carry their own time, 0 included; a bus's 0 means "not stamped".
        self.message_time = message_time
        self.last_line_t = None
        self.last_state = None
        self.posture = P.PostureAssembler()
        self.status = P.StatusAssembler()
        self.counters = P.CounterTracker()
        self.errors = collections.Counter()          # 'crc', 'dlc'
        self.unknown_ids = collections.Counter()
        self.frames = 0
        self.samples = 0
        self.status_cycles = 0
        # Publishing to Foxglove (armpose.recording.Recorder): times are absolute there.
        self.publisher = publisher
        self.hand_pose_half = None          # (counter, name, signals) awaiting its partner
        self.hand_poses = 0
        if csv_file is not None:
            csv_file.write(f'# armpose.monitor: t0_epoch={self.t0:.6f}\n')
            csv_file.write(','.join(CSV_COLUMNS) + '\n')

    def _print(self, line):
        if not self.quiet:
            print(line, file=self.out)

    def handle(self, msg):
        self.frames += 1
        stamp = msg.timestamp if self.message_time else (msg.timestamp or time.time())
        t_rx = stamp - self.t0
        try:
            name, signals = P.decode_message(msg)
        except P.UnknownIdError:
            self.unknown_ids[(msg.arbitration_id, msg.is_extended_id)] += 1
            return
        except P.DlcError:
            self.errors['dlc'] += 1
            return
        except P.CrcError:
            self.errors['crc'] += 1
            return
        if msg.arbitration_id in OTHER_IDS:
            if self.publisher is not None and name in HAND_POSE_MESSAGES:
                self._hand_pose(name, signals, t_rx)
            return
        self.counters.update(msg.arbitration_id, signals['Counter'])
        sample = self.posture.feed(name, signals, t_rx)
        if sample is not None:
            self.samples += 1
            if self.publisher is not None:
                self.publisher.posture(sample, self.t0 + t_rx)
            if self.csv_file is not None:
                self.csv_file.write(csv_row(sample, t_rx) + '\n')
            if (self.last_line_t is None or sample['state'] != self.last_state
                    or t_rx - self.last_line_t >= self.min_line_interval):
                self.last_line_t = t_rx
                self.last_state = sample['state']
                self._print(posture_line(sample, t_rx))
            return
        cycle = self.status.feed(name, signals, t_rx)
        if cycle is not None:
            self.status_cycles += 1
            if self.publisher is not None:
                self.publisher.status(cycle, self.t0 + t_rx)
            self._print(status_line(cycle, t_rx))

    def _hand_pose(self, name, signals, t_rx):
        """Pairs the robot's two pose halves by counter, as the board does."""
        counter = signals['Counter']
        half = self.hand_pose_half
        if half is None or half[0] != counter or half[1] == name:
            self.hand_pose_half = (counter, name, signals)
            return
        self.hand_pose_half = None
        both = {name: signals, half[1]: half[2]}
        w, o = both['HandPoseWrist'], both['HandPoseOrientation']
        wrist = (w['WristX'], w['WristY'], w['WristZ'])
        q = P.unit_quaternion(o['HandQ1'], o['HandQ2'], o['HandQ3'])
        self.hand_poses += 1
        self.publisher.robot_pose(wrist, q, self.t0 + t_rx)

    def report(self):
        """The closing report, as lines; call once at the end (it flushes open groups)."""
        self.posture.flush()
        self.status.flush()
        lines = [f'monitor: {self.frames} frames, {self.samples} posture samples, '
                 f'{self.status_cycles} status cycles',
                 f'  crc errors: {self.errors["crc"]}, length errors: {self.errors["dlc"]}']
        unknown = ', '.join(f'0x{i:0{8 if ext else 3}X}: {n}'
                            for (i, ext), n in sorted(self.unknown_ids.items()))
        lines.append(f'  unknown identifiers: {unknown or "none"}')
        problems = self.counters.problems()
        lines.append(f'  counter problems: {"none" if not problems else ""}')
        lines += [f'    {p}' for p in problems]
        for label, assembler in (('posture', self.posture), ('status', self.status)):
            if assembler.incomplete:
                lines.append(f'  incomplete {label} groups: {len(assembler.incomplete)}')
                for counter, missing in assembler.incomplete[:5]:
                    lines.append(f'    counter {counter}: missing {", ".join(missing)}')
            else:
                lines.append(f'  incomplete {label} groups: 0')
        return lines


def run(bus, monitor, duration=None, clock=time.monotonic):
    """Feed the bus's frames to monitor for duration seconds (None: until Ctrl-C)."""
    end = None if duration is None else clock() + duration
    try:
        while True:
            timeout = 0.1 if end is None else min(0.1, end - clock())
            if timeout <= 0:
                break
            msg = bus.recv(timeout)
            if msg is not None:
                monitor.handle(msg)
    except KeyboardInterrupt:
        pass


def log_messages(paths):
    """python-can Messages of candump -L logs, merged in time order (stable across files)."""
    from . import candump

    def messages(index, path):
        for frame in candump.read_log(path):
            yield (frame.time_us, index), can.Message(
                timestamp=frame.time_us * 1e-6, arbitration_id=frame.can_id, data=frame.data,
                is_extended_id=frame.kind == 'extended', is_error_frame=frame.kind == 'error',
                is_remote_frame=frame.kind == 'remote', is_fd=frame.kind == 'fd',
                channel=frame.interface)

    for _, msg in heapq.merge(*(messages(i, p) for i, p in enumerate(paths)),
                              key=lambda item: item[0]):
        yield msg


def make_publisher(args):
    """The Recorder for --mcap / --foxglove, or None (foxglove-sdk is only needed then)."""
    if not args.mcap and not args.foxglove:
        return None
    from . import clinical, osim, recording
    geometry = osim.load_geometry(args.calibration)
    settings = clinical.patient_settings(args.side, args.thorax_yaw, args.calibration)
    return recording.Recorder(geometry, settings['side'], settings['thorax_yaw_deg'],
                              mcap_path=args.mcap,
                              port=args.port if args.foxglove else None, host=args.host)


def main(argv=None, bus=None, on_publisher=None):
    """The command line; `bus` replaces the one --interface/--channel would open (tests),
    on_publisher(recorder) is called once the Foxglove recorder or server is up."""
    from . import clinical
    parser = argparse.ArgumentParser(prog='python -m armpose.monitor',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--channel', help='CAN channel, e.g. vcan0')
    parser.add_argument('--interface', default='socketcan',
                        help='python-can interface (default socketcan; virtual for tests)')
    parser.add_argument('--log', action='append', metavar='FILE',
                        help='read this candump -L log instead of a bus (repeatable)')
    parser.add_argument('--csv', help='record every posture sample to this CSV file')
    parser.add_argument('--duration', type=float, help='seconds to run (default: until Ctrl-C)')
    parser.add_argument('--quiet', action='store_true', help='print only the final report')
    parser.add_argument('--max-lines-per-s', type=float, default=10.0,
                        help='posture lines printed per second at most (default 10)')
    parser.add_argument('--mcap', help='record the Foxglove channels to this MCAP file')
    parser.add_argument('--foxglove', action='store_true',
                        help="serve the channels live on the Foxglove SDK's WebSocket server")
    parser.add_argument('--port', type=int, default=8765, help='server port (default 8765)')
    parser.add_argument('--host', default='127.0.0.1', help='server address (default localhost)')
    parser.add_argument('--calibration', help="the patient's calibration JSON (geometry)")
    clinical.add_patient_arguments(parser)
    args = parser.parse_args(argv)
    if bus is None and bool(args.channel) == bool(args.log):
        parser.error('give either --channel or --log')
    csv_file = open(args.csv, 'w', encoding='utf-8', newline='\n') if args.csv else None
    own_bus = bus is None and not args.log
    publisher = None
    try:
        publisher = make_publisher(args)
        if publisher is not None and on_publisher is not None:
            on_publisher(publisher)
        if publisher is not None and publisher.port is not None and not args.quiet:
            print(f'foxglove: ws://{args.host}:{publisher.port}')
        if args.log and bus is None:
            monitor = Monitor(csv_file, quiet=args.quiet, max_lines_per_s=args.max_lines_per_s,
                              t0=0.0, publisher=publisher, message_time=True)
            for msg in log_messages(args.log):
                monitor.handle(msg)
        else:
            if own_bus:
                bus = P.open_bus(args.interface, args.channel)
            monitor = Monitor(csv_file, quiet=args.quiet, max_lines_per_s=args.max_lines_per_s,
                              publisher=publisher)
            run(bus, monitor, args.duration)
        print('\n'.join(monitor.report()))
        if publisher is not None:
            print(f'foxglove: {publisher.messages} messages, {monitor.hand_poses} robot poses'
                  + (f', recorded to {args.mcap}' if args.mcap else ''))
    finally:
        if publisher is not None:
            publisher.close()
        if own_bus and bus is not None:
            bus.shutdown()
        if csv_file is not None:
            csv_file.close()
    return 0


if __name__ == '__main__':
    sys.exit(main())
