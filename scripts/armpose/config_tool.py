"""Read and write the board's parameters over CAN (ConfigRequest 0x080, ConfigResponse 0x081).

    python -m armpose.config_tool --channel vcan0 [--interface socketcan] [--timeout 1.0]
        get PARAM | set PARAM VALUE | save | reset-filter | restore-defaults | dump

PARAM is a name (upper-arm, forearm, accel-a, accel-b: m; posture-rate, status-rate: Hz;
pose-stale-ms, pose-fault-ms: ms) or a ParameterId number (0..255; the board answers
UnknownParameter for one it does not have). `dump` reads every parameter.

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
(its name is printed), 3 when it did not answer, 2 for a bad command line.
"""
import argparse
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
)
PARAMETER_BY_NAME = {name: number for name, number, _ in PARAMETERS}
UNITS = {number: unit for _, number, unit in PARAMETERS}
CLI_NAMES = {number: name for name, number, _ in PARAMETERS}
FLOAT32_MAX = struct.unpack('<f', b'\xff\xff\x7f\x7f')[0]


class NoAnswer(Exception):
    pass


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


def run_command(client, args, out=None):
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
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    filters = [{'can_id': RESPONSE_ID, 'can_mask': 0x7FF, 'extended': False}]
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
