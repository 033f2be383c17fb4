"""scripts/armpose/busload.py: the worst-case frame length and bus load by hand, the
defaults within the 50 % budget, and firmware/can/can_bus_budget.h equal to what the script
computes from the DBC."""
import os
import pathlib
import re
import subprocess

import cantools
import pytest

from armpose import busload

ROOT = pathlib.Path(__file__).resolve().parents[2]
BUDGET_H = ROOT / 'firmware/can/can_bus_budget.h'


@pytest.fixture(scope='module')
def db():
    return busload.load_database()


def header_constants():
    text = BUDGET_H.read_text()
    return {name: int(value) for name, value in
            re.findall(r'^#define (CAN_\w+) (\d+)u\b', text, re.MULTILINE)}


def test_frame_bits_by_hand():
    # 8 data bytes: 64 data bits + 44 overhead bits (SOF 1, ID 11, RTR 1, IDE 1, r0 1,
    # DLC 4, CRC 15, CRC delimiter 1, ACK 2, EOF 7); the 34 + 64 = 98 stuffable bits get at
    # most floor(97 / 4) = 24 stuff bits; 3 bits of interframe space: 135.
    assert busload.frame_bits(8) == 64 + 44 + 24 + 3 == 135
    # No data: 34 stuffable bits, floor(33 / 4) = 8 stuff bits.
    assert busload.frame_bits(0) == 0 + 44 + 8 + 3 == 55
    # Davis et al. 2007, eq. 2 with g = 34: (g + 8s + 13 + floor((g + 8s - 1) / 4)).
    for n in range(9):
        assert busload.frame_bits(n) == 34 + 8 * n + 13 + (34 + 8 * n - 1) // 4
    with pytest.raises(ValueError):
        busload.frame_bits(9)


def test_one_message_by_hand(db):
    wrist = db.get_message_by_name('HandPoseWrist')
    # 1 ms cycle: 1000 frames/s of 135 bits = 135,000 bit/s, 13.5 % of 1 Mbit/s.
    assert busload.message_rate_hz(wrist) == 1000.0
    assert busload.message_rate_hz(wrist) * busload.frame_bits(wrist.length) == 135_000
    # An event message counts at its least interval: 10 ms, 100 frames/s.
    assert busload.message_rate_hz(db.get_message_by_name('ConfigRequest')) == 100.0


def test_default_load_is_within_budget(db):
    # 2 x 1000 (hand pose) + 5 x 100 (posture) + 3 x 10 (status) + 2 x 100 (config) + 2 x 10
    # (calibration status and result) frames/s.
    assert busload.load_bits_per_s(db) == (2000 + 500 + 30 + 200 + 20) * 135 == 371_250
    assert busload.bitrate(db) == 1_000_000
    assert busload.load_percent(db) == pytest.approx(37.125)
    assert busload.load_percent(db) <= 50.0


def test_max_posture_rate(db):
    rate = busload.max_posture_rate_hz(db)
    # (500,000 - 2250 x 135) / (5 x 135) = 290.7
    assert rate == 290
    assert busload.load_percent(db, posture_rate_hz=rate) <= 50.0
    assert busload.load_percent(db, posture_rate_hz=rate + 1) > 50.0
    assert busload.max_posture_rate_hz(db, limit_percent=100.0) > rate


def test_header_equals_the_script(db):
    c = header_constants()
    assert c['CAN_BUS_BITRATE_BPS'] == busload.bitrate(db)
    assert c['CAN_BUS_FRAME_BITS_WORST'] == busload.frame_bits(8)
    assert c['CAN_BUS_LOAD_LIMIT_PERCENT'] == busload.LIMIT_PERCENT
    assert c['CAN_MAX_POSTURE_RATE_HZ'] == busload.max_posture_rate_hz(db)
    assert c['CAN_BUS_FIXED_FRAMES_PER_S'] == busload.fixed_frames_per_s(db)
    assert c['CAN_BUS_POSTURE_FRAMES'] == len(busload.posture_messages(db))
    status = [m for m in db.messages if m.name.startswith('Status')]
    assert c['CAN_BUS_STATUS_FRAMES'] == len(status)
    assert c['CAN_BUS_DEFAULT_STATUS_RATE_HZ'] == {busload.message_rate_hz(m) for m in status}.pop()
    assert c['CAN_BUS_DEFAULT_POSTURE_RATE_HZ'] == {
        busload.message_rate_hz(m) for m in busload.posture_messages(db)}.pop()


def test_event_message_needs_a_delay():
    text = '''VERSION ""
BS_:
BU_: A
BO_ 16 Event: 8 A
 SG_ X : 0|8@1+ (1,0) [0|255] "" A
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 65535;
BA_DEF_DEF_ "GenMsgCycleTime" 0;
'''
    database = cantools.database.load_string(text, 'dbc')
    with pytest.raises(ValueError, match='GenMsgDelayTime'):
        busload.message_rate_hz(database.messages[0])


def test_command_line():
    out = subprocess.run([str(ROOT / '.venv/bin/python'), '-m', 'armpose.busload'],
                         check=True, capture_output=True, text=True, cwd=ROOT,
                         env={**os.environ, 'PYTHONPATH': str(ROOT / 'scripts')}).stdout
    lines = out.splitlines()
    assert lines[0].startswith('can_frame_bits_worst: 135 bits')
    assert lines[1].startswith('can_bus_load_worst_percent: 37.1 %')
    assert lines[2].startswith('can_max_posture_rate_hz: 290 Hz')
    for line in lines:
        assert re.match(r'^[a-z0-9_]+: \S+ \S', line), line
