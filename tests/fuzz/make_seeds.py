#!/usr/bin/env python3
"""Writes the hand-made seeds of tests/fuzz/corpus/<target>/ (files named seed-*).

The encodings are the targets' own (see the comment at the top of each fuzz_*.c); the
targets seal frames themselves, so no CRC is computed here. Files found by the fuzzer and
kept after a `-merge=1` sit beside these under their SHA-1 names and are not touched.

    python3 tests/fuzz/make_seeds.py            # rewrite the seed-* files
"""
import pathlib
import struct

CORPUS = pathlib.Path(__file__).resolve().parent / 'corpus'

# ---------------------------------------------------------------------------------------
# can_receiver: a header byte, then [selector][detail][dlc][8 data bytes] per frame.
WRIST, ORIENTATION, CONFIG = 0x00, 0x05, 0x0a   # selectors of the accepted identifiers
RAW_CRC = 0x30                                  # selector bits: keep the CRC byte as given
TIMEOUT = 0xc0                                  # selector bits: a pose timeout first


def frame(selector, data, dlc=8, detail=0):
    data = bytes(data)
    assert len(data) == 8
    return bytes([selector, detail, dlc]) + data


def pose_half(selector, a, b, c, counter):
    return frame(selector, struct.pack('<hhhBB', a, b, c, counter & 0x0f, 0))


def request(op, param, value, counter, selector=CONFIG):
    return frame(selector, bytes([op, param]) + struct.pack('<f', value) + bytes([counter, 0]))


def request_bits(op, param, bits, counter):
    return frame(CONFIG, bytes([op, param]) + struct.pack('<I', bits) + bytes([counter, 0]))


def pose_pair(counter, wrist=(6000, -2000, 8000), quat=(3000, -4000, 5000)):
    return pose_half(WRIST, *wrist, counter) + pose_half(ORIENTATION, *quat, counter)


def receiver_seeds():
    seeds = {}
    seeds['pose-pairs'] = b'\x00' + b''.join(pose_pair(c) for c in range(1, 6))
    seeds['pose-pairs-reversed'] = b'\x00' + b''.join(
        pose_half(ORIENTATION, 100, 200, 300, c) + pose_half(WRIST, -100, -200, -300, c)
        for c in range(14, 20))
    # Full scale wrist; |q_v| = 1 exactly (q0 = 0), just past it (renormalised), too far.
    seeds['pose-edges'] = b'\x00' + b''.join([
        pose_pair(1, (32767, -32767, 0), (32767, 0, 0)),
        pose_pair(2, (0, 0, 0), (18918, 18918, 18918)),     # sum just above 32767^2
        pose_pair(3, (0, 0, 0), (18919, 18919, 18919)),     # beyond the tolerance
        pose_pair(4, (-32768, 0, 0), (0, 0, 0)),            # raw -32768: out of range
        pose_pair(5, (0, 0, 0), (0, -32768, 0)),
        pose_pair(6, (0, 0, 0), (0, 0, 0)),                 # the identity
    ])
    seeds['pose-orphans'] = b'\x00' + b''.join([
        pose_half(WRIST, 1, 2, 3, 1), pose_half(WRIST, 1, 2, 3, 2),        # second wrist
        pose_half(ORIENTATION, 1, 2, 3, 4),                                # other counter
        pose_half(WRIST | TIMEOUT, 1, 2, 3, 5),                            # timeout first
        pose_half(ORIENTATION, 1, 2, 3, 5),
    ])
    seeds['pose-counters'] = b'\x00' + b''.join([
        pose_pair(1), pose_pair(1),          # repeated
        pose_pair(9),                        # a jump of 8: resynchronises
        pose_pair(10), pose_pair(0),         # a jump of 6 passes
        pose_half(WRIST, 0, 0, 0, 1), pose_half(ORIENTATION, 0, 0, 0, 2),
    ])
    seeds['bad-frames'] = b'\x00' + b''.join([
        frame(WRIST, bytes(8), dlc=0), frame(ORIENTATION, bytes(8), dlc=7),
        frame(CONFIG, bytes(8), dlc=9), frame(CONFIG, bytes(8), dlc=255),
        frame(WRIST | RAW_CRC, bytes(8)),                  # CRC left wrong
        frame(ORIENTATION | RAW_CRC, bytes(7) + b'\xff'),
        frame(0x0d, bytes(8), detail=0x24),                # 0x120: unknown
        frame(0x0e, bytes(8), detail=0x00),                # 0x100 with bit 11 set
        frame(0x0f, bytes(8), detail=0x00),                # 0xffffffff
    ])
    seeds['saturated'] = b'\x01' + b''.join([
        frame(0x0d, bytes(8), detail=0x24)] * 4 + [frame(WRIST | RAW_CRC, bytes(8))] * 3 +
        [pose_half(WRIST, 1, 2, 3, 1), pose_half(WRIST, 1, 2, 3, 2),
         pose_half(WRIST, 1, 2, 3, 2), pose_half(WRIST, 1, 2, 3, 12)])
    # Every operation on every parameter, then the values at and past the bounds.
    counter = 0
    frames = []
    for op in range(6):
        for param in range(10):
            counter += 1
            frames.append(request(op, param, 1.0, counter))
    seeds['config-all'] = b'\x00' + b''.join(frames)
    edge_bits = [0x00000000, 0x80000000, 0x476a6000, 0x476a6001, 0x7f800000, 0xff800000,
                 0x7fc00000, 0x7f800001, 0x00000001, 0x007fffff, 0xbf800000, 0x7f7fffff]
    seeds['config-values'] = b'\x00' + b''.join(
        request_bits(1, 1 + i % 8, bits, i + 1) for i, bits in enumerate(edge_bits))
    seeds['config-counters'] = b'\x00' + b''.join([
        request(0, 1, 0.0, 3), request(0, 1, 0.0, 3), request(0, 1, 0.0, 2),
        request(0xf0, 1, 0.0, 0xf7), request(15, 255, 0.0, 8)])
    return seeds


# ---------------------------------------------------------------------------------------
# app_loop: three header bytes, then events (kind byte, payload).
FRESH, FROM_RECORD, TRACKING = 0, 2, 3
RAW_OP, RAW_PARAM, RAW_COUNTER, CORRUPT = 0x10, 0x20, 0x40, 0x80


def ev_request(op, param, value=None, bits=None, mode=None, mods=0, counter=0, corruption=0):
    if mode is None:
        mode = 0
        raw = struct.unpack('<I', struct.pack('<f', value))[0] if bits is None else bits
    else:
        raw = 0 if bits is None else bits
    return bytes([0x00 | mods, op, param, mode]) + struct.pack('<I', raw) + \
        bytes([counter, corruption])


def ev_adc(n=1, flags=0x20, step=0, channel=0, count=0, mods=0):
    return bytes([0x08 | mods, flags, max(n - 1, 0), step, channel]) + struct.pack('<I', count)


def ev_poses(flags=0, corruption=0):
    return bytes([0x06, flags, corruption])


def ev_frame(id_sel, dlc, data, mods=0):
    return bytes([0x0c | mods, id_sel, dlc]) + bytes(data)


def ev_time(ms):
    return bytes([0x0d]) + struct.pack('<H', ms)


def ev_bus(room, passive=False, bus_off=False):
    return bytes([0x0e, room | (0x08 if passive else 0) | (0x10 if bus_off else 0)])


REBOOT = bytes([0x0f])
PARAM_VALUES = {1: 0.31, 2: 0.28, 3: 0.09, 4: 0.21, 5: 50.0, 6: 20.0, 7: 30.0, 8: 800.0}


def app_loop_seeds():
    seeds = {}
    for start, name in ((FRESH, 'fresh'), (TRACKING, 'tracking')):
        events = []
        for op in range(6):
            for param in range(10):
                events.append(ev_request(op, param, PARAM_VALUES.get(param, 1.0)))
        seeds[f'config-all-{name}'] = bytes([start, 0, 0]) + b''.join(events)
    table = b''.join(ev_request(1, 1 + i % 8, mode=1 | (i << 2)) for i in range(41))
    seeds['config-table'] = bytes([FRESH, 0, 0]) + table
    seeds['config-integers'] = bytes([FRESH, 0, 0]) + b''.join(
        ev_request(1, p, mode=3, bits=v) for p in (5, 6, 7, 8)
        for v in (0, 1, 3, 40, 125, 1000, 60000, 70000))
    seeds['save-reboot'] = bytes([FRESH, 0, 0]) + b''.join([
        ev_request(1, 1, 0.31), ev_request(2, 0, 0.0), REBOOT, ev_request(0, 1, 0.0),
        ev_request(4, 0, 0.0), ev_request(2, 0, 0.0), REBOOT])
    seeds['save-storage-fails'] = bytes([FRESH, 0x21, 0]) + b''.join([
        ev_request(1, 2, 0.28), ev_request(2, 0, 0.0), ev_request(2, 0, 0.0),
        ev_request(2, 0, 0.0), REBOOT])
    seeds['save-torn'] = bytes([FROM_RECORD, 0x10, 40]) + b''.join([
        ev_request(1, 5, 20.0), ev_request(2, 0, 0.0), REBOOT, ev_request(2, 0, 0.0), REBOOT])
    seeds['boot-record-clock'] = bytes([FROM_RECORD | 0x04 | 0x08, 0, 0]) + b''.join([
        ev_request(0, 5, 0.0), ev_adc(20), ev_request(3, 0, 0.0), REBOOT])
    seeds['tracking-busy'] = bytes([TRACKING, 0, 0]) + b''.join([
        ev_request(2, 0, 0.0), ev_request(1, 5, 25.0), ev_adc(10), ev_request(3, 0, 0.0),
        ev_adc(5), ev_request(2, 0, 0.0), ev_request(1, 1, 0.32), ev_adc(5)])
    seeds['pose-loss'] = bytes([TRACKING, 0, 0]) + b''.join([
        ev_adc(30, flags=0x21), ev_time(600), ev_adc(3, flags=0x21), ev_request(2, 0, 0.0),
        ev_adc(5), ev_request(0, 7, 0.0)])
    seeds['adc-odd'] = bytes([FRESH, 0, 0]) + b''.join([
        ev_poses(), ev_adc(5), ev_adc(1, flags=0x02, channel=3, count=0xffffffff),
        ev_adc(1, flags=0x02, channel=9, count=0, mods=0x40), ev_adc(1, flags=0x04, step=5),
        ev_adc(1, flags=0x08, step=1), ev_adc(1, flags=0x10), ev_adc(5)])
    seeds['bus-jam'] = bytes([TRACKING, 0, 0]) + b''.join([
        ev_bus(0), ev_adc(12), ev_request(0, 1, 0.0), ev_request(0, 2, 0.0),
        ev_bus(1, passive=True), ev_adc(3), ev_bus(3, bus_off=True), ev_adc(12)])
    seeds['frames-odd'] = bytes([FRESH, 0, 0]) + b''.join([
        ev_request(0, 1, 0.0, mods=CORRUPT, corruption=0x07),
        ev_request(0, 1, 0.0, mods=RAW_COUNTER, counter=5),
        ev_request(0, 1, 0.0, mods=RAW_COUNTER, counter=5),     # a repeat: dropped
        ev_request(0x97, 0xfe, 0.0, mods=RAW_OP | RAW_PARAM),
        ev_frame(2, 7, bytes(8)), ev_frame(2, 8, bytes(8)), ev_frame(3, 8, bytes(8)),
        ev_frame(0x10, 8, bytes(8), mods=0x10), ev_frame(0, 8, bytes(8), mods=0x20),
        ev_poses(flags=0x08, corruption=0x85), ev_poses(flags=0x28, corruption=0x03),
        ev_poses(flags=0x01), ev_poses(flags=0x06), ev_poses(flags=0x10)])
    # Each channel stuck low, then high, then a pair disagreeing, while tracking: the
    # front end's channel and reference faults, lost redundancy, gyro faults.
    stuck = []
    for channel in range(14):
        for count in (0, 0xffffffff):
            stuck.append(ev_adc(4, flags=0x22, channel=channel, count=count))
        stuck.append(ev_adc(4, flags=0x22, channel=channel | (((channel + 1) % 14) << 4),
                            count=9000, mods=0x40))
    seeds['sensor-faults'] = bytes([TRACKING, 0, 0]) + b''.join(stuck)
    # Poses with a flipped bit, resealed: valid frames with a pose the estimator refuses.
    seeds['pose-absurd'] = bytes([TRACKING, 0, 0]) + b''.join(
        ev_poses(flags=0x28, corruption=c) + ev_adc(2, flags=0x21)
        for c in (0x0f, 0x17, 0x27, 0x8f, 0x97, 0xa7, 0x2e))
    seeds['bus-jam-drops'] = bytes([TRACKING, 0, 0]) + b''.join([
        ev_bus(0), ev_adc(32), ev_request(0, 1, 0.0), ev_adc(10), ev_bus(4), ev_adc(4)])
    # The second write of a save (the header) stops after 4 bytes: a record that does not
    # count, then a good one beside it.
    seeds['save-torn-header'] = bytes([FRESH, 0x20, 4]) + b''.join([
        ev_request(1, 6, 20.0), ev_request(2, 0, 0.0), REBOOT, ev_request(2, 0, 0.0), REBOOT])
    # Sealed hand pose frames with values out of range, a half left waiting through a pose
    # loss, samples before any pose, and the robot coming back after the loss.
    wrist_min = struct.pack('<hhhBB', -32768, 0, 0, 1, 0)
    quat_min = struct.pack('<hhhBB', 0, -32768, 0, 2, 0)
    too_long = struct.pack('<hhhBB', 30000, 30000, 0, 3, 0)
    seeds['pose-range-loss'] = bytes([FRESH, 0, 0]) + b''.join([
        ev_adc(3, flags=0x21), ev_frame(0, 8, wrist_min), ev_frame(1, 8, quat_min),
        ev_frame(1, 8, too_long),
        ev_adc(20), ev_poses(flags=0x02), ev_adc(1, flags=0x01), ev_time(700),
        ev_adc(2, flags=0x21), ev_adc(5), ev_request(0, 8, 0.0)])
    return seeds


def main():
    for target, seeds in (('can_receiver', receiver_seeds()), ('app_loop', app_loop_seeds())):
        directory = CORPUS / target
        directory.mkdir(parents=True, exist_ok=True)
        for old in directory.glob('seed-*'):
            old.unlink()
        for name, data in seeds.items():
            (directory / f'seed-{name}').write_bytes(data)
        print(f'{target}: {len(seeds)} seeds in {directory}')


if __name__ == '__main__':
    main()
