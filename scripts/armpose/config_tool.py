"""Read and write the board's parameters over CAN (ConfigRequest 0x080, ConfigResponse 0x081).

    python -m armpose.config_tool --channel vcan0 [--interface socketcan] [--timeout 1.0]
        get PARAM | set PARAM VALUE | save | reset-filter | restore-defaults | dump
        | calibrate [--seconds S] [--finish-after S] [--output CAL.json] [--accept]
        | apply CAL.json [--save]

PARAM is a name (upper-arm, forearm, accel-a, accel-b: m; posture-rate, status-rate: Hz;
pose-stale-ms, pose-fault-ms: ms; shoulder-x/y/z, accel-a-x/y/z, accel-b-x/y/z: m, the
calibration's positions; mount-q1/q2/q3: the mounting quaternion's vector part, q0 >= 0
implied) or a ParameterId number (0..255; the board answers UnknownParameter for one it
does not have). `dump` reads every parameter.

`calibrate` starts the board's calibration (StartCalibration), shows the seconds collected
(CalibrationStatus 0x1A0) while the patient moves, optionally ends the collection early
(FinishCalibration after --finish-after seconds), waits for the fit, gathers the result's
pages (CalibrationResult 0x1A1), prints it and writes it to --output in armpose-sim's
calibration file format. A good result is then accepted (AcceptCalibration: the board
stores it in its settings, in flash) with --accept or when the user answers yes, and
rejected otherwise; a poor one is rejected and its reasons printed. `apply CAL.json` writes
a calibration file's parameters with Write requests (save with --save).

Each request carries a new Counter and the tool waits for the ConfigResponse echoing it
(and the operation and parameter): --timeout seconds, --save-timeout for save (the board
erases a flash sector first). The board drops a request whose Counter repeats its previous
one unanswered, and another run of this tool may have used it: so an unanswered request is
sent once more with the next Counter (--retries). If only the answer was lost, the retry
runs the operation twice: harmless for read, write and restore-defaults, a second filter
restart for reset-filter, and for save an answer of Busy (the board saves at most once a
second); --retries 0 avoids that. Requests are at least 10 ms apart (the DBC's
GenMsgDelayTime).

Exit status: 0 when every answer is Ok, 1 when the board answered with an error result
(its name is printed) or a calibration was poor, 3 when it did not answer (or a
calibration's frames stopped coming), 2 for a bad command line or an unreadable file.
"""
import argparse
import json
import math
import random
import struct
import sys
import time

import can

from . import can_protocol as P

REQUEST = 'ConfigRequest'
RESPONSE = 'ConfigResponse'
REQUEST_ID = P.message(REQUEST).frame_id
RESPONSE_ID = P.message(RESPONSE).frame_id
OPERATIONS = {name: number for number, name in P.choices(REQUEST, 'Operation').items()}
RESULT_NAMES = P.choices(RESPONSE, 'Result')
PARAMETER_NAMES = P.choices(REQUEST, 'ParameterId')     # number -> DBC name
OK = 0
MIN_REQUEST_INTERVAL_S = P.message(REQUEST).dbc.attributes['GenMsgDelayTime'].value / 1000.0

EXIT_OK = 0
EXIT_RESULT = 1
EXIT_USAGE = 2
EXIT_NO_ANSWER = 3

# Command-line name, ParameterId, unit (config_link.h, app_settings.h).
PARAMETERS = (
    ('upper-arm', 1, 'm'),
    ('forearm', 2, 'm'),
    ('accel-a', 3, 'm'),
    ('accel-b', 4, 'm'),
    ('posture-rate', 5, 'Hz'),
    ('status-rate', 6, 'Hz'),
    ('pose-stale-ms', 7, 'ms'),
    ('pose-fault-ms', 8, 'ms'),
    ('shoulder-x', 9, 'm'),
    ('shoulder-y', 10, 'm'),
    ('shoulder-z', 11, 'm'),
    ('mount-q1', 12, ''),
    ('mount-q2', 13, ''),
    ('mount-q3', 14, ''),
    ('accel-a-x', 15, 'm'),
    ('accel-a-y', 16, 'm'),
    ('accel-a-z', 17, 'm'),
    ('accel-b-x', 18, 'm'),
    ('accel-b-y', 19, 'm'),
    ('accel-b-z', 20, 'm'),
)
PARAMETER_BY_NAME = {name: number for name, number, _ in PARAMETERS}
UNITS = {number: unit for _, number, unit in PARAMETERS}
CLI_NAMES = {number: name for name, number, _ in PARAMETERS}
FLOAT32_MAX = struct.unpack('<f', b'\xff\xff\x7f\x7f')[0]


class NoAnswer(Exception):
    pass


# --- Calibration (firmware/app/app_calibration.h, firmware/can/calibration_link.h) --------

STATUS = 'CalibrationStatus'
RESULT = 'CalibrationResult'
STATUS_ID = P.message(STATUS).frame_id
RESULT_ID = P.message(RESULT).frame_id
CALIBRATION_STATES = P.choices(STATUS, 'CalibrationState')     # number -> name
CALIBRATION_PAGES = P.message(RESULT).get_signal_by_name('Page').maximum + 1
# The values of the result in the order of the file (and of the DBC's signals).
FILE_VECTORS = (('upper_arm_m', ('UpperArm',)), ('forearm_m', ('Forearm',)),
                ('shoulder_m', ('ShoulderX', 'ShoulderY', 'ShoulderZ')),
                ('mount', ('MountQ0', 'MountQ1', 'MountQ2', 'MountQ3')),
                ('accel_a_m', ('AccelAX', 'AccelAY', 'AccelAZ')),
                ('accel_b_m', ('AccelBX', 'AccelBY', 'AccelBZ')),
                ('gyro_bias_radps', ('GyroBiasX', 'GyroBiasY', 'GyroBiasZ')))
# firmware/calibration.c, calibration_reason_text: the file names reasons by these.
REASON_TEXTS = (
    'too little movement collected (at least 30 s of reaching are needed)',
    'the fit did not converge',
    'the measurements do not fit the arm model (a band slipping, a moving shoulder, '
    'or a wrong minimum)',
    'shoulder_m poorly observed: reach in more directions',
    'upper_arm_m poorly observed: raise and lower the arm more',
    'forearm_m poorly observed: the elbow barely moved',
    'mount poorly observed: the elbow or the humeral rotation barely moved',
    'accelerometer positions poorly observed: too slow to show the lever arm',
    'gyro bias poorly observed',
    'the result is outside what the estimator accepts',
    'the session was longer than the store: only its start was used',
)
TRUNCATED_BIT = 10                # only says what was left out: still good


def reason_texts(reasons):
    return [REASON_TEXTS[bit] if bit < len(REASON_TEXTS) else f'reason bit {bit}'
            for bit in range(16) if reasons & (1 << bit)]


class CalibrationPages:
    """The pages of CalibrationResult until every one has come (in any order)."""

    def __init__(self):
        self.pages = {}

    def feed(self, signals):
        self.pages[int(signals['Page'])] = signals

    def complete(self):
        return len(self.pages) == CALIBRATION_PAGES

    def signals(self):
        merged = {}
        for page in sorted(self.pages):
            merged.update({k: v for k, v in self.pages[page].items()
                           if k not in ('Page', 'Counter', 'Crc')})
        return merged


def calibration_record(signals, reasons):
    """The calibration as armpose-sim's file holds it (host_sim/calibration_file.h)."""
    def part(prefix):
        record = {}
        for key, names in FILE_VECTORS:
            values = [float(signals[prefix + n]) for n in names]
            record[key] = values[0] if len(values) == 1 else values
        return record
    record = part('')
    record['uncertainty'] = part('Sd')
    good = (reasons & ~(1 << TRUNCATED_BIT)) == 0
    record['quality'] = {'verdict': 'good' if good else 'poor',
                         'reasons': reason_texts(reasons)}
    record['samples_used'] = int(signals['SamplesUsed'])
    return record


def _number(value):
    return 'null' if not math.isfinite(value) else f'{value:.9g}'


def calibration_json(record):
    """The file's text, laid out as armpose-sim --calibrate writes it."""
    def block(values, indent):
        lines = []
        for key, names in FILE_VECTORS:
            v = values[key]
            text = _number(v) if len(names) == 1 else \
                '[' + ', '.join(_number(x) for x in v) + ']'
            lines.append(f'{indent}  "{key}": {text}')
        return ',\n'.join(lines)
    quality = record['quality']
    reasons = ', '.join(json.dumps(r) for r in quality['reasons'])
    return ('{\n' + block(record, '') + ',\n  "uncertainty": {\n' +
            block(record['uncertainty'], '  ') + '\n  },\n' +
            f'  "quality": {{"verdict": "{quality["verdict"]}", "reasons": [{reasons}]}},\n'
            f'  "samples_used": {record["samples_used"]}\n}}\n')


def read_calibration_file(path):
    """The parameters of a calibration file: {key: value or list}. Raises ValueError."""
    with open(path, encoding='utf-8') as handle:
        record = json.load(handle)
    if not isinstance(record, dict):
        raise ValueError('not a JSON object')
    values = {}
    for key, names in FILE_VECTORS[:-1]:           # the bias is the filter's to estimate
        value = record.get(key)
        count = len(names)
        items = [value] if count == 1 else value
        if not isinstance(items, list) or len(items) != count or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                for x in items):
            raise ValueError(f'{key}: expected {count} finite number(s)')
        values[key] = [float(x) for x in items]
    return values


def calibration_writes(values):
    """(ParameterId, value) of the Write requests that set a calibration's parameters."""
    mount = values['mount']
    norm = math.sqrt(sum(c * c for c in mount))
    if not norm > 0:
        raise ValueError('mount: not a rotation (zero quaternion)')
    sign = -1.0 if mount[0] < 0 else 1.0       # the board implies q0 >= 0
    vector = [sign * c / norm for c in mount[1:]]
    n = PARAMETER_BY_NAME
    writes = [(n['upper-arm'], values['upper_arm_m'][0]),
              (n['forearm'], values['forearm_m'][0])]
    writes += list(zip((n['shoulder-x'], n['shoulder-y'], n['shoulder-z']),
                       values['shoulder_m']))
    writes += list(zip((n['mount-q1'], n['mount-q2'], n['mount-q3']), vector))
    writes += list(zip((n['accel-a-x'], n['accel-a-y'], n['accel-a-z']), values['accel_a_m']))
    writes += list(zip((n['accel-b-x'], n['accel-b-y'], n['accel-b-z']), values['accel_b_m']))
    return writes


def parameter_number(text):
    """argparse type: a parameter name or number."""
    if text in PARAMETER_BY_NAME:
        return PARAMETER_BY_NAME[text]
    try:
        number = int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f'unknown parameter {text!r}; one of {", ".join(PARAMETER_BY_NAME)} '
            'or a number 0..255') from None
    if not 0 <= number <= 255:
        raise argparse.ArgumentTypeError(f'parameter number {number} is not 0..255')
    return number


def float32_value(text):
    """argparse type: a value the request's IEEE float can carry (NaN included)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if math.isfinite(value) and abs(value) > FLOAT32_MAX:
        raise argparse.ArgumentTypeError(f'{text} does not fit a 32-bit float')
    return value


def describe_parameter(number):
    name = PARAMETER_NAMES.get(number)
    if name is None:
        return f'parameter {number}'
    return f'{CLI_NAMES.get(number, name)} ({name})'


def format_value(number, value):
    unit = UNITS.get(number, '')
    if unit in ('Hz', 'ms') and math.isfinite(value) and value == round(value):
        text = str(int(value))
    else:
        text = f'{value:.7g}'
    return f'{text} {unit}'.rstrip()


class ConfigClient:
    """Requests and their matching responses over one bus."""

    def __init__(self, bus, timeout=1.0, retries=1, counter=None, clock=time.monotonic):
        self.bus = bus
        self.timeout = timeout
        self.retries = retries
        self.counter = random.randrange(P.COUNTER_MODULUS) if counter is None else counter
        self.clock = clock
        self.last_sent = None
        self.ignored = 0       # responses that failed to decode or answered someone else

    def _send(self, operation, parameter, value):
        if self.last_sent is not None:
            wait = self.last_sent + MIN_REQUEST_INTERVAL_S - self.clock()
            if wait > 0:
                time.sleep(wait)
        frame_id, data = P.encode(REQUEST, {'Operation': operation, 'ParameterId': parameter,
                                            'Value': value}, self.counter, strict=False)
        self.bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))
        self.last_sent = self.clock()

    def _wait(self, operation, parameter, timeout):
        end = self.clock() + timeout
        while True:
            remaining = end - self.clock()
            if remaining <= 0:
                return None
            msg = self.bus.recv(remaining)
            if msg is None:
                return None
            if msg.arbitration_id != RESPONSE_ID or msg.is_extended_id:
                continue
            try:
                _, signals = P.decode_message(msg)
            except P.ProtocolError:
                self.ignored += 1
                continue
            if (signals['Counter'], signals['Operation'], signals['ParameterId']) == \
                    (self.counter, operation, parameter):
                return signals
            self.ignored += 1

    def request(self, operation, parameter=0, value=0.0, timeout=None):
        """The ConfigResponse signals; raises NoAnswer when every attempt timed out."""
        timeout = self.timeout if timeout is None else timeout
        for _ in range(1 + self.retries):
            self._send(operation, parameter, value)
            response = self._wait(operation, parameter, timeout)
            self.counter = P.next_counter(self.counter)
            if response is not None:
                return response
        raise NoAnswer(f'no ConfigResponse within {timeout:g} s '
                       f'({1 + self.retries} attempt(s)): is the board on the bus '
                       'and the channel right?')


def _result_name(result):
    return RESULT_NAMES.get(result, f'result {result}')


def do_read(client, number, out):
    response = client.request(OPERATIONS['Read'], number)
    if response['Result'] != OK:
        print(f'error: get {describe_parameter(number)}: {_result_name(response["Result"])}',
              file=sys.stderr)
        return EXIT_RESULT
    print(f'{describe_parameter(number)} = {format_value(number, response["Value"])}',
          file=out)
    return EXIT_OK


def do_write(client, number, value, out):
    response = client.request(OPERATIONS['Write'], number, value)
    if response['Result'] != OK:
        after = ''
        if number in UNITS:
            after = f'; it stays {format_value(number, response["Value"])}'
        print(f'error: set {describe_parameter(number)} to {value:g}: '
              f'{_result_name(response["Result"])}{after}', file=sys.stderr)
        return EXIT_RESULT
    print(f'{describe_parameter(number)} = {format_value(number, response["Value"])} '
          '(not saved: run save to keep it)', file=out)
    return EXIT_OK


def do_operation(client, name, label, out, timeout=None):
    response = client.request(OPERATIONS[name], timeout=timeout)
    if response['Result'] != OK:
        print(f'error: {label}: {_result_name(response["Result"])}', file=sys.stderr)
        return EXIT_RESULT
    print(f'{label}: Ok', file=out)
    return EXIT_OK


def do_apply(client, path, save, out, save_timeout):
    try:
        writes = calibration_writes(read_calibration_file(path))
    except (OSError, ValueError) as error:
        print(f'error: apply {path}: {error}', file=sys.stderr)
        return EXIT_USAGE
    # One write at a time must leave valid settings: a point may pass the other's old
    # position, a mount component may make the vector part too long for a moment. What is
    # refused is tried again once the rest has moved.
    pending = writes
    for _ in range(3):
        refused = []
        for number, value in pending:
            response = client.request(OPERATIONS['Write'], number, value)
            if response['Result'] != OK:
                refused.append((number, value, response['Result']))
        pending = [(number, value) for number, value, _ in refused]
        if not pending:
            break
    if pending:
        for number, value, result in refused:
            print(f'error: apply: set {describe_parameter(number)} to {value:g}: '
                  f'{_result_name(result)}', file=sys.stderr)
        return EXIT_RESULT
    for number, value in writes:
        print(f'{describe_parameter(number)} = {format_value(number, value)}', file=out)
    if save:
        return do_operation(client, 'SaveToFlash', 'save', out, timeout=save_timeout)
    print('not saved: run save to keep them', file=out)
    return EXIT_OK


def _calibration_frames(client, until):
    """(name, signals) of calibration frames until the clock passes `until` (or None)."""
    while True:
        remaining = until - client.clock()
        if remaining <= 0:
            return
        msg = client.bus.recv(min(remaining, 0.5))
        if msg is None:
            if client.clock() >= until:
                return
            yield None, None
            continue
        if msg.arbitration_id not in (STATUS_ID, RESULT_ID) or msg.is_extended_id:
            continue
        try:
            yield P.decode_message(msg)
        except P.ProtocolError:
            client.ignored += 1


def print_calibration(record, signals, out):
    quality = record['quality']
    print(f'calibration: {quality["verdict"]}, {record["samples_used"]} samples, '
          f'{int(signals["WindowsUsed"])} windows, {int(signals["Iterations"])} iterations, '
          f'residual {signals["Residual"] * 1e3:.3f} mrad, IMU '
          f'{signals["TimeOffset"] * 1e3:.2f} ms behind the pose', file=out)
    for key, names in FILE_VECTORS:
        value, sd = record[key], record['uncertainty'][key]
        if len(names) == 1:
            value, sd = [value], [sd]
        text = ', '.join(f'{v:.6f}' for v in value)
        spread = ', '.join(f'{s:.6f}' for s in sd)
        print(f'  {key} = {text}  (sd {spread})', file=out)
    for reason in quality['reasons']:
        print(f'  reason: {reason}', file=out)


def do_calibrate(client, args, out, ask=None):
    """Start, follow, fetch, report, then accept or reject."""
    seconds = args.seconds
    response = client.request(OPERATIONS['StartCalibration'], 0, seconds)
    if response['Result'] != OK:
        print(f'error: calibrate: start: {_result_name(response["Result"])}', file=sys.stderr)
        return EXIT_RESULT
    target = response['Value']
    print(f'calibration started: collecting {target:g} s; the patient reaches as usual',
          file=out)
    started = client.clock()
    finish_at = None if args.finish_after is None else started + args.finish_after
    deadline = started + target + args.wait
    pages = CalibrationPages()
    state, shown, reasons = None, None, 0
    result_seen = False
    for name, signals in _calibration_frames(client, deadline):
        if finish_at is not None and client.clock() >= finish_at and state == 'Collecting':
            finish_at = None
            answer = client.request(OPERATIONS['FinishCalibration'])
            if answer['Result'] != OK:
                print(f'error: calibrate: finish: {_result_name(answer["Result"])}',
                      file=sys.stderr)
                return EXIT_RESULT
            print(f'collection ended after {answer["Value"]:.2f} s', file=out)
        if name == STATUS:
            state = CALIBRATION_STATES.get(int(signals['CalibrationState']))
            progress = (state, int(signals['Collected']))
            if progress != shown:
                shown = progress
                print(f'{state}: {signals["Collected"]:.2f} of {int(signals["Target"])} s',
                      file=out)
            if state == 'Result':
                result_seen = True
                reasons = int(signals['Reasons'])
            elif state == 'Idle' and result_seen is False and client.clock() > started + 1:
                print('error: calibrate: the board dropped the calibration', file=sys.stderr)
                return EXIT_RESULT
        elif name == RESULT and result_seen:
            pages.feed(signals)
            if pages.complete():
                break
    if not pages.complete():
        print('error: calibrate: no complete result within '
              f'{target + args.wait:g} s', file=sys.stderr)
        return EXIT_NO_ANSWER
    signals = pages.signals()
    record = calibration_record(signals, reasons)
    print_calibration(record, signals, out)
    if args.output:
        with open(args.output, 'w', encoding='utf-8') as handle:
            handle.write(calibration_json(record))
        print(f'written to {args.output}', file=out)
    if record['quality']['verdict'] != 'good':
        client.request(OPERATIONS['RejectCalibration'])
        print('calibration poor: rejected, the settings are unchanged', file=out)
        return EXIT_RESULT
    accept = args.accept
    if not accept and ask is not None:
        accept = ask('store this calibration in the board? [y/N] ')
    if not accept:
        client.request(OPERATIONS['RejectCalibration'])
        print('calibration rejected: the settings are unchanged', file=out)
        return EXIT_OK
    answer = client.request(OPERATIONS['AcceptCalibration'],
                            timeout=max(args.timeout, args.save_timeout))
    if answer['Result'] != OK:
        print(f'error: calibrate: accept: {_result_name(answer["Result"])}', file=sys.stderr)
        return EXIT_RESULT
    print('calibration accepted: stored in the board\'s settings', file=out)
    return EXIT_OK


def _ask_terminal(prompt):
    if not sys.stdin.isatty():
        return False
    try:
        return input(prompt).strip().lower() in ('y', 'yes')
    except EOFError:
        return False


def run_command(client, args, out=None, ask=_ask_terminal):
    out = sys.stdout if out is None else out
    if args.command == 'get':
        return do_read(client, args.parameter, out)
    if args.command == 'set':
        return do_write(client, args.parameter, args.value, out)
    if args.command == 'save':
        return do_operation(client, 'SaveToFlash', 'save', out,
                            timeout=max(args.timeout, args.save_timeout))
    if args.command == 'reset-filter':
        return do_operation(client, 'ResetFilter', 'reset-filter', out)
    if args.command == 'restore-defaults':
        return do_operation(client, 'RestoreDefaults', 'restore-defaults', out)
    if args.command == 'calibrate':
        return do_calibrate(client, args, out, ask)
    if args.command == 'apply':
        return do_apply(client, args.file, args.save, out,
                        max(args.timeout, args.save_timeout))
    if args.command == 'dump':
        status = EXIT_OK
        for _, number, _ in PARAMETERS:
            status = max(status, do_read(client, number, out))
        return status
    raise AssertionError(args.command)


def build_parser():
    parser = argparse.ArgumentParser(prog='python -m armpose.config_tool',
                                     description=__doc__.splitlines()[0])
    P.add_bus_arguments(parser)
    parser.add_argument('--timeout', type=float, default=1.0,
                        help='seconds to wait for each answer (default 1)')
    parser.add_argument('--save-timeout', type=float, default=3.0,
                        help='seconds to wait for the answer to save (default 3)')
    parser.add_argument('--retries', type=int, default=1,
                        help='resends of an unanswered request, new Counter each (default 1)')
    parser.add_argument('--counter', type=int, choices=range(P.COUNTER_MODULUS),
                        metavar='0..15', help='Counter of the first request (default random)')
    commands = parser.add_subparsers(dest='command', required=True)
    get = commands.add_parser('get', help='read one parameter')
    get.add_argument('parameter', type=parameter_number, metavar='PARAM')
    put = commands.add_parser('set', help='write one parameter (until restart; save keeps it)')
    put.add_argument('parameter', type=parameter_number, metavar='PARAM')
    put.add_argument('value', type=float32_value, metavar='VALUE')
    commands.add_parser('save', help='store the parameters in flash')
    commands.add_parser('reset-filter', help='restart the estimator')
    commands.add_parser('restore-defaults', help='go back to the default parameters')
    commands.add_parser('dump', help='read every parameter')
    calibrate = commands.add_parser('calibrate', help="run the board's calibration")
    calibrate.add_argument('--seconds', type=float, default=0.0,
                           help='seconds to collect (30..64; default 0: the board\'s 60)')
    calibrate.add_argument('--finish-after', type=float, metavar='S',
                           help='end the collection after S seconds (FinishCalibration)')
    calibrate.add_argument('--wait', type=float, default=30.0,
                           help='seconds beyond the collection to wait for the result '
                           '(default 30)')
    calibrate.add_argument('--output', metavar='CAL.json',
                           help="write the result in armpose-sim's calibration format")
    calibrate.add_argument('--accept', action='store_true',
                           help='store a good result without asking')
    apply = commands.add_parser('apply', help="write a calibration file's parameters")
    apply.add_argument('file', metavar='CAL.json')
    apply.add_argument('--save', action='store_true', help='then store them in flash')
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    filters = [{'can_id': frame_id, 'can_mask': 0x7FF, 'extended': False}
               for frame_id in (RESPONSE_ID, STATUS_ID, RESULT_ID)]
    with P.open_bus(args.interface, args.channel, can_filters=filters) as bus:
        client = ConfigClient(bus, args.timeout, max(0, args.retries), args.counter)
        try:
            return run_command(client, args)
        except NoAnswer as error:
            print(f'error: {args.command}: {error}', file=sys.stderr)
            return EXIT_NO_ANSWER
        except can.CanError as error:
            print(f'error: {args.command}: CAN: {error}', file=sys.stderr)
            return EXIT_NO_ANSWER


if __name__ == '__main__':
    sys.exit(main())
