#!/usr/bin/env python3
"""Writes the hand-made seeds of tests/fuzz/corpus/<target>/ (files named seed-*).

The encodings are the targets' own (see the comment at the top of each fuzz_*.c and of
fuzz_estimator_input.h); the CAN targets seal frames themselves, so no CRC is computed for
them. The session and candump seeds start from the first rows of tests/golden/ (a simulated
session), written as the simulator and the robot write them. Files found by the fuzzer and
kept after a `-merge=1` sit beside these under their SHA-1 names and are not touched.

    python3 tests/fuzz/make_seeds.py            # rewrite the seed-* files
"""
import csv
import pathlib
import struct

CORPUS = pathlib.Path(__file__).resolve().parent / 'corpus'
GOLDEN = pathlib.Path(__file__).resolve().parents[1] / 'golden'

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


# ---------------------------------------------------------------------------------------
# estimator_float, estimator_fixed (the same bytes): a header byte, then records
# [control][flags][repeat]?[raw flags: 4]?[raw dt: 4]? [target][how][argument]?...
(E_DT_ZERO, E_DT_TINY, E_DT_SUBNORMAL, E_DT_NEGATIVE, E_DT_NAN, E_DT_INF, E_DT_MINUS_INF,
 E_DT_1MS) = range(8)
(E_DT_JITTER, E_DT_BELOW_GAP, E_DT_BEYOND_GAP, E_DT_50US, E_DT_100US, E_DT_HUGE,
 E_DT_RAW) = range(9, 16)
E_SETTLE_SHORT = 0x08
(E_F_ACCEL_SAT, E_F_GYRO_SAT, E_F_GX, E_F_GY, E_F_GZ, E_F_STALE, E_F_FX,
 E_F_RAW) = (1 << i for i in range(8))
# targets: 0..15 single values, 16 hand scaled, 17 wrist scaled, 18 accelerometers scaled,
# 19 gyro scaled; E_STAY keeps the change for the following records
E_GYRO_X, E_ACC_A_X, E_ACC_B_X, E_WRIST_X, E_HAND_W = 0, 3, 6, 9, 12
E_HAND, E_WRIST, E_ACCEL, E_GYRO = 16, 17, 18, 19
E_STAY = 0x80
(E_NAN, E_INF, E_MINUS_INF, E_SUBNORMAL, E_MINUS_SUBNORMAL, E_ZERO, E_MINUS_ZERO, E_HUGE,
 E_FLT_MAX, E_TINY) = range(10)
E_RAW, E_PLUS_1E4, E_PLUS_1E2, E_PLUS_1, E_POW2, E_SMALL_INT = range(10, 16)


def e_change(target, how, argument=None, stay=False):
    data = bytes([target | (E_STAY if stay else 0), how])
    if (how & 0x0f) == E_RAW:
        data += struct.pack('<I', argument)
    elif (how & 0x0f) in (E_PLUS_1E4, E_PLUS_1E2, E_PLUS_1):
        data += bytes([(argument + 128) & 0xff])
    return data


def e_power(exponent):
    """The how byte of a factor 2^exponent, -8..7."""
    return E_POW2 | ((exponent + 8) << 4)


def e_record(dt=E_DT_1MS, flags=0, times=1, raw_flags=None, raw_dt=None, changes=()):
    control = dt | (len(changes) << 4) | (0x80 if times > 1 else 0)
    assert len(changes) <= 7 and 1 <= times <= 256
    data = bytes([control, flags | (E_F_RAW if raw_flags is not None else 0)])
    if times > 1:
        data += bytes([times - 1])
    if raw_flags is not None:
        data += struct.pack('<I', raw_flags)
    if dt == E_DT_RAW:
        data += struct.pack('<f', raw_dt)
    return data + b''.join(changes)


def estimator_seeds():
    seeds = {}
    seeds['rest'] = bytes([0]) + e_record(times=200)
    seeds['rest-tracking'] = bytes([E_SETTLE_SHORT]) + e_record(times=100)
    # A second of 99 ms steps, then a gap that restarts, then 1 ms steps.
    seeds['gaps'] = bytes([0]) + e_record(E_DT_BELOW_GAP, times=12) + e_record(E_DT_BEYOND_GAP) + \
        e_record(times=30) + e_record(E_DT_HUGE) + e_record(times=5)
    seeds['rejected-first'] = bytes([0]) + e_record(changes=[e_change(E_GYRO_X + 1, E_NAN)]) + \
        e_record(E_DT_ZERO, changes=[e_change(E_HAND, E_ZERO)]) + e_record(E_DT_NAN, times=3) + \
        e_record(times=20)
    seeds['dt-classes'] = bytes([E_SETTLE_SHORT]) + e_record(times=30) + b''.join(
        e_record(dt) + e_record(times=3) for dt in range(15)) + \
        e_record(E_DT_RAW, raw_dt=1e-7) + e_record(E_DT_RAW, raw_dt=-0.0) + \
        e_record(E_DT_JITTER, times=50)
    values = []
    for target in range(16):
        how = (E_NAN, E_INF, E_MINUS_INF, E_SUBNORMAL, E_HUGE, E_FLT_MAX | 0x10, E_TINY,
               E_MINUS_ZERO)[target % 8]
        values.append(e_record(changes=[e_change(target, how)]) + e_record(times=2))
    seeds['values'] = bytes([E_SETTLE_SHORT]) + e_record(times=30) + b''.join(values)
    seeds['hand-norms'] = bytes([E_SETTLE_SHORT]) + e_record(times=30) + b''.join(
        e_record(changes=[e_change(E_HAND, e_power(e))]) for e in range(-8, 8)) + b''.join(
        e_record(changes=[e_change(E_HAND, E_PLUS_1E4, k)])
        for k in (-127, -60, -5, 5, 60, 127)) + \
        e_record(changes=[e_change(E_HAND_W, E_SMALL_INT | (7 << 4)),
                          e_change(E_HAND_W + 1, E_ZERO)])
    seeds['input-flags'] = bytes([E_SETTLE_SHORT]) + e_record(times=30) + b''.join(
        e_record(flags=1 << bit, times=4) + e_record(times=2) for bit in range(7)) + \
        e_record(raw_flags=0xffffffff, times=3) + e_record(raw_flags=0x0000f800) + \
        e_record(times=5)
    # The gyro axes unusable for a long time while tracking, every combination.
    seeds['gyro-unusable'] = bytes([E_SETTLE_SHORT]) + e_record(times=30) + b''.join(
        e_record(flags=mask << 2, times=256) for mask in (7, 1, 2, 4, 3, 6)) + e_record(times=50)
    seeds['wrist-moves'] = bytes([E_SETTLE_SHORT]) + e_record(times=30) + b''.join([
        e_record(changes=[e_change(E_WRIST, E_PLUS_1E2, 5, stay=True)], times=20),
        e_record(changes=[e_change(E_WRIST, E_PLUS_1E2, 40, stay=True)], times=20),
        e_record(changes=[e_change(E_WRIST, E_PLUS_1E2, -90, stay=True)], times=20),
        e_record(changes=[e_change(E_WRIST, e_power(-7))], times=3),
        e_record(changes=[e_change(E_WRIST_X, E_HUGE)], times=3),
        e_record(changes=[e_change(E_WRIST, E_PLUS_1, 100)], times=3),
        e_record(times=20)])
    seeds['shock'] = bytes([E_SETTLE_SHORT]) + e_record(times=30) + b''.join([
        e_record(changes=[e_change(E_ACCEL, e_power(1))], times=10),
        e_record(changes=[e_change(E_ACCEL, E_PLUS_1, 25)], times=10),
        e_record(flags=E_F_ACCEL_SAT, times=10),
        e_record(changes=[e_change(E_GYRO, E_PLUS_1, 100)], times=10),
        e_record(changes=[e_change(E_GYRO_X, E_SMALL_INT | (15 << 4)),
                          e_change(E_GYRO_X + 2, E_PLUS_1, 3)], times=10),
        e_record(flags=E_F_GYRO_SAT | E_F_GX, times=10), e_record(times=60)])
    seeds['stale-pose'] = bytes([0]) + e_record(flags=E_F_STALE, times=10) + e_record(times=5) + \
        e_record(flags=E_F_STALE, times=100) + e_record(times=10)
    # The board turned on the arm, the shoulder away from the robot's origin.
    seeds['mounted'] = bytes([0x80 | E_SETTLE_SHORT]) + e_record(E_DT_JITTER, times=60) + \
        e_record(flags=E_F_STALE, times=20) + e_record(E_DT_BELOW_GAP, times=11) + \
        e_record(changes=[e_change(E_WRIST, E_PLUS_1E2, 50, stay=True)], times=30)
    for variant in range(8):
        header = variant | ((variant % 4) << 4) | (E_SETTLE_SHORT if variant % 2 else 0)
        seeds[f'variant-{variant}'] = bytes([header]) + e_record(E_DT_JITTER, times=60) + \
            e_record(E_DT_BEYOND_GAP) + \
            e_record(changes=[e_change(E_ACC_A_X, E_PLUS_1E2, 30)], times=20) + \
            e_record(E_DT_BELOW_GAP, times=11)
    return seeds


# ---------------------------------------------------------------------------------------
# session_reader: a mode byte (bit 0: ADC), then the file.

def golden_rows(name, count):
    with open(GOLDEN / name, newline='') as f:
        lines = [line for line in f if not line.startswith('#')]
    rows = list(csv.reader(lines))
    return rows[0], rows[1:1 + count]


def session_reader_seeds():
    seeds = {}
    header, rows = golden_rows('fast.csv', 6)
    si = ','.join(header) + '\n' + ''.join(','.join(r) + '\n' for r in rows)
    seeds['golden-si'] = b'\x00' + si.encode()
    adc_header, adc_rows = golden_rows('frontend.csv', 6)
    adc_cols = [i for i, name in enumerate(adc_header) if name.startswith('adc_')]
    pose_cols = [header.index(n) for n in ('wrist_x', 'wrist_y', 'wrist_z', 'hand_q0',
                                           'hand_q1', 'hand_q2', 'hand_q3')]
    t_col = adc_header.index('t')
    names = ['t'] + [header[i] for i in pose_cols] + [adc_header[i] for i in adc_cols] + \
        ['gyro_x']
    lines = [','.join(names)]
    for pose, adc in zip(rows, adc_rows):
        lines.append(','.join([adc[t_col]] + [pose[i] for i in pose_cols] +
                              [adc[i] for i in adc_cols] + ['not read']))
    seeds['golden-adc'] = b'\x01' + ('\n'.join(lines) + '\n').encode()
    # The layout's freedoms: a byte order mark, comments, blanks, CRLF, columns in another
    # order, a last line without its newline.
    short = ['t'] + header[1:17]
    shuffled = short[::-1]
    body = ['\t' + ' , '.join(shuffled)] + [
        ', '.join(reversed(r[:17])) for r in rows[:3]] + [','.join(reversed(rows[3][:17]))]
    seeds['layout'] = b'\x00' + ('\ufeff# armpose session\r\n  # comment\r\n\r\n' +
                                 '\r\n'.join(body)).encode()
    numbers = ['nan', 'inf', '-Infinity', '0x1.8p-3', '1e400', '-1e-400', '4.9e-324',
               'NAN(123)', '+.5', '5.', '-0', '1e39']
    value_rows = []
    for k, text in enumerate(numbers):
        r = rows[0][:17]
        r[0] = f'{k * 0.001:.6f}'
        r[1 + k % 16] = text
        value_rows.append(','.join(r))
    seeds['values'] = b'\x00' + (','.join(short) + '\n' + '\n'.join(value_rows) +
                                 '\n\n\n').encode()
    head = ','.join(short) + '\n'
    good = ','.join(rows[0][:17]) + '\n'
    later = ','.join(rows[1][:17]) + '\n'
    errors = {
        'duplicate': ','.join(short + ['gyro_y']) + '\n' + good,
        'missing': ','.join(short[:-2]) + '\n',
        'empty-name': ','.join(short) + ',,x\n',
        'quoted': ','.join(short) + ',"x"\n',
        'blank-inside': head + good + '\n' + later,
        'comment-inside': head + good + '# late\n' + later,
        't-backwards': head + later + good,
        't-nan': head + 'nan' + good[good.index(','):],
        'bad-value': head + good.replace(rows[0][5], '1.2.3', 1),
        'fields': head + good[:-1] + ',7\n' + later.rsplit(',', 3)[0] + '\n',
        'binary': head + good[:40] + '\x1b[31m\xff\x00,' + good[40:],
    }
    for name, text in errors.items():
        seeds[f'error-{name}'] = b'\x00' + text.encode('latin-1')
    adc_text = '\n'.join(lines[:3]) + '\n'
    first = lines[1].split(',')
    seeds['error-adc-count'] = b'\x01' + (adc_text + ','.join(
        first[:9] + ['-3'] + first[10:]).replace(first[0], '0.56', 1) + '\n').encode()
    seeds['error-adc-time'] = b'\x01' + (lines[0] + '\n' + ','.join(
        ['-0.001'] + first[1:]) + '\n').encode()
    return seeds


# ---------------------------------------------------------------------------------------
# candump_log: [filters | rows - 1 << 2][period], then the log (candump -L).

def crc8_j1850(can_id, data):
    crc = 0xff
    for byte in bytes([can_id >> 8, can_id & 0xff]) + bytes(data[:7]):
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1d) & 0xff if crc & 0x80 else (crc << 1) & 0xff
    return crc ^ 0xff


def sealed(can_id, payload, counter):
    data = bytearray(payload[:6]) + bytes([counter & 0x0f, 0])
    data[7] = crc8_j1850(can_id, data)
    return bytes(data)


def log_line(time_us, can_id, data, iface='vcan0'):
    stamp = f'({time_us // 1000000}.{time_us % 1000000:06d})'
    return f'{stamp} {iface} {can_id:03X}#{data.hex().upper()}'


def robot_log(rows, start_us=1700000000000000):
    lines = []
    for k, row in enumerate(rows):
        t = start_us + k * 1000
        wrist = [round(float(v) / 5e-5) for v in row[10:13]]
        q = [float(v) for v in row[13:17]]
        if q[0] < 0:
            q = [-v for v in q]
        quat = [round(v * 32767) for v in q[1:]]
        lines.append(log_line(t, 0x100, sealed(0x100, struct.pack('<hhh', *wrist), k)))
        lines.append(log_line(t + 20, 0x101, sealed(0x101, struct.pack('<hhh', *quat), k)))
    return lines


def candump_log_seeds():
    seeds = {}
    _, rows = golden_rows('fast.csv', 20)
    robot = robot_log(rows)
    board = 0 | (19 << 2)
    seeds['robot'] = bytes([board, 0]) + ('\n'.join(robot) + '\n').encode()
    request = log_line(1700000000004500, 0x080, sealed(0x080, bytes([0, 1, 0, 0, 0, 0]), 1))
    mixed = robot[:4] + [
        '# a comment line, as canplayer skips it',
        request + ' T',
        '(1700000000002100) vcan0 20000004#0004000000000000',   # error frame: controller
        '(1700000000002200) vcan0 20000040#0000000000000000',   # bus-off
        '(1700000000002300) vcan0 20000100#0000000000000000',   # restarted
        '(1700000000002400) vcan0 12345678#DEADBEEF',           # extended
        '(1700000000002500) vcan0 123#R',
        '(1700000000002600) vcan0 123#R8',
        '(1700000000002700) vcan0 123##1AABBCCDD',              # CAN FD
        '(1700000000002800) can1 0FF#11.22.33.44 R',
        '(1700000000002900) vcan0 101#aabbccddeeff0011\r',
    ] + robot[6:]
    seeds['mixed'] = bytes([board, 0]) + ('\n'.join(mixed) + '\n').encode()
    seeds['accept-all'] = bytes([1 | (7 << 2), 1]) + ('\n'.join(
        log_line(1000 + 50 * k, (0x7ff * k) // 15, bytes(range(k % 9))) for k in range(16)) +
        '\n').encode()
    seeds['one-filter'] = bytes([2 | (3 << 2), 0x20]) + ('\n'.join(
        log_line(2000000 + 1000 * k, 0x100 + k, bytes([k] * 8)) for k in range(12))).encode()
    seeds['slow-rows'] = bytes([0 | (9 << 2), 2]) + ('\n'.join(robot[::3]) + '\n').encode()
    errors = {
        'backwards': [robot[2], robot[0]],
        'odd-hex': [robot[0], '(1700000000000500) vcan0 100#ABC'],
        'nine-bytes': [robot[0], '(1700000000000500) vcan0 100#001122334455667788'],
        'id-digits': ['(1700000000000500) vcan0 10#00'],
        'id-range': ['(1700000000000500) vcan0 800#00'],
        'micro-digits': ['(1700000000.00050) vcan0 100#00'],
        'no-iface': ['(1700000000.000500)  100#00'],
        'trailing': [robot[0] + ' X'],
        'fd-error': ['(1700000000.000500) vcan0 20000004##100'],
        'long-line': [robot[0], '(1700000000.000600) vcan0 100#' + '00' * 300],
        'seconds': ['(1234567890123.000000) vcan0 100#00'],
    }
    for name, lines in errors.items():
        seeds[f'error-{name}'] = bytes([board, 0]) + ('\n'.join(lines) + '\n').encode()
    # A NUL byte, then a frame exactly where a 511-byte read of the line ends: a reader
    # that stops at the NUL would see a comment, then the frame as a line of its own.
    smuggled = '#\0' + 'x' * 509 + '(1700000000.000100) vcan0 101#1122334455667788'
    seeds['error-nul-smuggle'] = bytes([board, 0]) + (
        smuggled + '\n' + robot[2] + '\n').encode()
    return seeds


# ---------------------------------------------------------------------------------------
# calibration_file: the file's bytes.

def calibration_file_seeds():
    valid = ('{\n  "upper_arm_m": 0.301906556,\n  "forearm_m": 0.323813081,\n'
             '  "shoulder_m": [0.0152612226, -0.0603968911, 0.0418772176],\n'
             '  "mount": [0.999994576, -0.00224062847, 0.00201658951, 0.0014081077],\n'
             '  "accel_a_m": [-0.0322000235, -0.00761349173, -0.13525939],\n'
             '  "accel_b_m": [-0.0498970374, -0.0120780747, -0.255259395],\n'
             '  "gyro_bias_radps": [0.0297991689, -0.0034275928, 0.0147134289],\n'
             '  "uncertainty": {"upper_arm_m": 8.1e-05, "mount": [1e-06, 0.00013, 0.0003, 0.00015]},\n'
             '  "quality": {"verdict": "good", "reasons": []},\n  "samples_used": 60000\n}\n')
    return {
        'valid': valid.encode(),
        'missing-key': valid.replace('"forearm_m": 0.323813081,', '').encode(),
        'twice': valid.replace('"samples_used"', '"upper_arm_m"').encode(),
        'short-vector': valid.replace('[0.0152612226, -0.0603968911, 0.0418772176]',
                                      '[0.0152612226, -0.0603968911]').encode(),
        'escapes-and-nesting': b'{"a\\u0041\\n": [[[{"b": null}]], true, false, -0.0e-0], '
                               + valid[1:].encode(),
        'huge-number': valid.replace('0.301906556', '1e39').encode(),
        'subnormal': valid.replace('0.301906556', '1e-45').encode(),
        'deep': b'{"a": ' + b'[' * 40 + b']' * 40 + b'}',
        'nul': valid.replace('"quality"', '"qual\0ity"').encode(),
    }


def main():
    estimator = estimator_seeds()
    for target, seeds in (('can_receiver', receiver_seeds()), ('app_loop', app_loop_seeds()),
                          ('session_reader', session_reader_seeds()),
                          ('candump_log', candump_log_seeds()),
                          ('estimator_float', estimator), ('estimator_fixed', estimator),
                          ('calibration_file', calibration_file_seeds())):
        directory = CORPUS / target
        directory.mkdir(parents=True, exist_ok=True)
        for old in directory.glob('seed-*'):
            old.unlink()
        for name, data in seeds.items():
            (directory / f'seed-{name}').write_bytes(data)
        print(f'{target}: {len(seeds)} seeds in {directory}')


if __name__ == '__main__':
    main()
