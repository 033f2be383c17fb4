"""Worst-case CAN bus load of the armpose protocol, from the DBC's cycle times.

Frame length with worst-case bit stuffing, 11-bit identifier, n data bytes, in bits:

    C(n) = 8n + 44 + floor((34 + 8n - 1) / 4) + 3

44 bits of frame overhead (SOF 1, identifier 11, RTR 1, IDE 1, r0 1, DLC 4, CRC 15, CRC
delimiter 1, ACK 2, EOF 7), of which the 34 from SOF to the end of the CRC plus the 8n data
bits are subject to stuffing, at worst one stuff bit per 4 after the first, and 3 bits of
interframe space. This is eq. 2 of Davis, Burns, Bril, Lukkien, "Controller Area Network
(CAN) schedulability analysis: Refuted, revisited and revised", Real-Time Systems 35(3),
2007 (g = 34 for standard frames, 13 = 10 unstuffed trailer bits + 3 interframe). An 8-byte
frame is 135 bits: 135 us at 1 Mbit/s.

A cyclic message counts at 1000 / GenMsgCycleTime per second; an event message
(GenMsgCycleTime 0) at its worst case, 1000 / GenMsgDelayTime (the least time between two
of them). The bit rate is the DBC's Baudrate attribute.

    python -m armpose.busload [--dbc FILE] [--limit-percent 50]
"""
import argparse
import math
import pathlib

import cantools

ROOT = pathlib.Path(__file__).resolve().parents[2]
DBC = ROOT / 'firmware/can/armpose.dbc'
LIMIT_PERCENT = 50.0
# The five frames of one posture sample; their rate is the PostureRate parameter.
POSTURE_PREFIX = 'Posture'


def frame_bits(data_bytes):
    """Worst-case bits on the bus of a standard (11-bit) data frame, interframe space
    included."""
    if not 0 <= data_bytes <= 8:
        raise ValueError(f'classic CAN carries 0..8 data bytes, not {data_bytes}')
    return 8 * data_bytes + 44 + (34 + 8 * data_bytes - 1) // 4 + 3


def _attribute(message, name):
    attribute = message.dbc.attributes.get(name) if message.dbc else None
    return attribute.value if attribute is not None else None


def message_rate_hz(message):
    """Worst-case frames per second of one message."""
    if message.is_extended_frame:
        raise ValueError(f'{message.name}: the armpose protocol uses 11-bit identifiers only')
    cycle_ms = message.cycle_time or 0
    if cycle_ms > 0:
        return 1000.0 / cycle_ms
    delay_ms = _attribute(message, 'GenMsgDelayTime') or 0
    if delay_ms <= 0:
        raise ValueError(f'{message.name}: an event message needs GenMsgDelayTime > 0 to '
                         'bound its load')
    return 1000.0 / delay_ms


def bitrate(database):
    attribute = database.dbc.attributes.get('Baudrate') if database.dbc else None
    if attribute is None:
        raise ValueError('the DBC has no Baudrate attribute')
    return int(attribute.value)


def posture_messages(database):
    return [m for m in database.messages if m.name.startswith(POSTURE_PREFIX)]


def load_bits_per_s(database, posture_rate_hz=None):
    """Worst-case bits per second; posture_rate_hz replaces the posture frames' DBC rate."""
    total = 0.0
    for message in database.messages:
        rate = message_rate_hz(message)
        if posture_rate_hz is not None and message.name.startswith(POSTURE_PREFIX):
            rate = posture_rate_hz
        total += rate * frame_bits(message.length)
    return total


def load_percent(database, posture_rate_hz=None):
    return 100.0 * load_bits_per_s(database, posture_rate_hz) / bitrate(database)


def fixed_frames_per_s(database):
    """Frames per second of everything but posture and status: what the board cannot
    change."""
    return sum(message_rate_hz(m) for m in database.messages
               if not m.name.startswith((POSTURE_PREFIX, 'Status')))


def max_posture_rate_hz(database, limit_percent=LIMIT_PERCENT):
    """The largest whole posture rate (Hz) at which the worst-case load stays within the
    limit, every other message at its DBC rate."""
    budget = limit_percent / 100.0 * bitrate(database)
    others = load_bits_per_s(database, posture_rate_hz=0.0)
    per_sample = sum(frame_bits(m.length) for m in posture_messages(database))
    if not per_sample:
        raise ValueError('the DBC has no posture messages')
    return max(0, math.floor((budget - others) / per_sample))


def load_database(path=DBC):
    return cantools.database.load_file(str(path), strict=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--dbc', default=str(DBC))
    parser.add_argument('--limit-percent', type=float, default=LIMIT_PERCENT)
    args = parser.parse_args()
    database = load_database(args.dbc)
    print(f'can_frame_bits_worst: {frame_bits(8)} bits (8-byte standard frame, worst-case '
          'stuffing, interframe space)')
    print(f'can_bus_load_worst_percent: {load_percent(database):.1f} % '
          f'(at {bitrate(database) // 1000} kbit/s, DBC cycle times)')
    print(f'can_max_posture_rate_hz: {max_posture_rate_hz(database, args.limit_percent)} Hz '
          f'(worst-case load <= {args.limit_percent:g} %)')


if __name__ == '__main__':
    main()
