"""The estimator on the emulated Cortex-M4F (QEMU netduinoplus2, build/target-emu/) against the
host build (build/host/armpose-sim) on the same simulated session, sample by sample; the
target's posture formatter against printf; the target's session reader against the host's
error messages; the instruction counter and the stack measurement.

Tolerance. Both builds do the same IEEE float arithmetic: the host is x86-64 SSE (no x87, no
FMA at -O3 on baseline x86-64), the target FPv4-SP with -std=c99, hence -ffp-contract=off,
so no fused multiply-adds either, and the session text parses to the same doubles on both
(both link replay/number_text: the correctly rounded double). Only libm could differ, and
the step calls none that differ: the angles come from firmware/arctangent.c (the same code on
both), sqrtf is correctly rounded on both, and sinf/cosf run only beyond the rotation-vector
series (half angles above 0.025 rad in one step, after a long gap). Measured over fast seeds
1-3, wall seed 1 and slow seed 2, 20 s each, in both modes: the posture files are byte for
byte identical (with newlib's atan2f/asinf against glibc's the joint angles differed by up to
1.2e-7 rad). The bound below stays 1e-6 for every value, 4 ulp at pi, so that a 1-2 ulp libm
difference on the rare sinf/cosf path would still pass, while anything the estimator could
get wrong shows at 1e-4 or more. t is compared as text (same double, same formatter), flags exactly.

ADC mode (--adc, the board application on the adc_* columns, replay/app_replay.c on
both): the same session, the same bound, for the same reason. The front end adds only
integer steps and IEEE float adds, multiplies and divides (its libm calls, sqrtf and floorf,
run at initialisation and are exact), the frame time is integer arithmetic on the parsed
double (replay/replay_frame.c), the application's dt an integer difference times a
float constant.
The application's summary (final state, faults, every counter) must be the same text.

These tests fail, not skip, when the cross toolchain or QEMU is missing: `make test`
installs them (scripts/apt-packages.txt)."""
import math
import os
import pathlib
import random
import re
import struct
import subprocess

import pytest

from armpose import emu, session, simulate

ROOT = pathlib.Path(__file__).resolve().parents[2]
# The build directory (the Makefile's BUILD): several engineers may share one checkout, each
# with a tree of their own.
BUILD = os.environ.get('ARMPOSE_BUILD', 'build')
ELF = ROOT / BUILD / 'target-emu/armpose-emu.elf'
BOARD_ELF = ROOT / BUILD / 'target-emu/armpose-emu-board.elf'
HOST_SIM = ROOT / BUILD / 'host/armpose-sim'
TOLERANCE = 1e-6
SCENARIO, DURATION_S, SEED = 'fast', 2.0, 3

POSTURE_HEADER = ('t,qs0,qs1,qs2,qs3,qe0,qe1,qe2,qe3,qw0,qw1,qw2,qw3,'
                  'theta1,theta2,theta3,theta4,theta5,theta6,theta7,bias_x,bias_y,bias_z,flags')
FIELD_RE = [re.compile(r'-?\d+\.\d{6}')] + [re.compile(r'-?\d+\.\d{9}|nan')] * 22 \
    + [re.compile(r'\d+')]


def make(target):
    result = subprocess.run(['make', '--no-print-directory', '-C', str(ROOT), f'BUILD={BUILD}',
                             target],
                            capture_output=True, text=True, timeout=600)
    if result.returncode != 0:
        pytest.fail(f'make {target} failed:\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}')


@pytest.fixture(scope='module')
def images():
    missing = emu.missing_tools_message()
    if missing:
        pytest.fail(missing)
    make(str(ELF.relative_to(ROOT)))
    make(str(HOST_SIM.relative_to(ROOT)))
    return ELF


@pytest.fixture(scope='module')
def work(tmp_path_factory):
    return tmp_path_factory.mktemp('target')


@pytest.fixture(scope='module')
def session_csv(work):
    """The simulated session both modes replay (with its adc_* columns)."""
    columns = simulate.simulate(SCENARIO, DURATION_S, SEED)
    session.write_session(work / 'session.csv', columns, columns.comments)
    return 'session.csv'


@pytest.fixture(scope='module')
def replayed(images, work, session_csv):
    """Both builds on one simulated session: (host rows, target rows, target stdout)."""
    subprocess.run([str(HOST_SIM), '--input', session_csv, '--output', 'host.csv', '--quiet'],
                   cwd=work, check=True, timeout=60)
    result = emu.run(images, ['--input', 'session.csv', '--output', 'target.csv', '--bench',
                              '--quiet'], cwd=work, timeout=120)
    assert result.returncode == 0, result.stderr
    host = (work / 'host.csv').read_text().splitlines()
    target = (work / 'target.csv').read_text().splitlines()
    return host, target, result.stdout


@pytest.fixture(scope='module')
def replayed_adc(images, work, session_csv):
    """Both builds in ADC mode on the same session: (host rows, target rows, host stderr,
    target stderr)."""
    host = subprocess.run([str(HOST_SIM), '--adc', '--input', session_csv, '--output',
                           'host_adc.csv'], cwd=work, capture_output=True, text=True,
                          timeout=60)
    assert host.returncode == 0, host.stderr
    result = emu.run(images, ['--adc', '--input', session_csv, '--output', 'target_adc.csv'],
                     cwd=work, timeout=120)
    assert result.returncode == 0, result.stderr
    return ((work / 'host_adc.csv').read_text().splitlines(),
            (work / 'target_adc.csv').read_text().splitlines(), host.stderr, result.stderr)


def largest_difference(host, target):
    """Every row's format, t and flags identical; the largest value difference and where."""
    assert target[0] == POSTURE_HEADER == host[0]
    assert len(target) == len(host) == int(DURATION_S * 1000) + 2
    worst = (0.0, None)
    for line_number, (h, t) in enumerate(zip(host[1:], target[1:]), start=2):
        hf, tf = h.split(','), t.split(',')
        assert len(tf) == len(hf) == 24, f'line {line_number}'
        for i, (field, pattern) in enumerate(zip(tf, FIELD_RE)):
            assert pattern.fullmatch(field), f'line {line_number} column {i + 1}: {field!r}'
        assert tf[0] == hf[0], f'line {line_number}: t'
        assert tf[23] == hf[23], f'line {line_number}: flags {tf[23]} != {hf[23]}'
        for i in range(1, 23):
            difference = abs(float(tf[i]) - float(hf[i]))
            assert math.isfinite(difference), f'line {line_number} column {i + 1}'
            if difference > worst[0]:
                worst = (difference, (line_number, host[0].split(',')[i]))
    return worst


def test_target_output_matches_host_on_every_sample(replayed):
    host, target, _ = replayed
    worst = largest_difference(host, target)
    assert worst[0] <= TOLERANCE, f'largest difference {worst[0]:.3g} at {worst[1]}'
    print(f'largest host-target difference: {worst[0]:.3g} at {worst[1]}')


def test_target_adc_mode_matches_host_on_every_sample(replayed_adc):
    host, target, _, _ = replayed_adc
    worst = largest_difference(host, target)
    assert worst[0] <= TOLERANCE, f'largest difference {worst[0]:.3g} at {worst[1]}'
    print(f'largest host-target difference in ADC mode: {worst[0]:.3g} at {worst[1]}')


def test_target_adc_mode_summary_matches_host(replayed_adc):
    """The same application state and counters, word for word; only the host times itself."""
    _, _, host, target = replayed_adc
    host_lines = [re.sub(r' \([0-9.]+ s, [0-9]+ samples/s\)$', '', line)
                  for line in host.splitlines()]
    assert [line.replace('armpose-sim: ', '', 1) for line in host_lines] \
        == [line.replace('armpose-emu: ', '', 1) for line in target.splitlines()]
    rows = int(DURATION_S * 1000) + 1
    assert target.splitlines()[1] == (
        f'armpose-emu: app: state=tracking faults=none frames={rows} frames_lost=0 '
        'frames_out_of_order=0 samples_rejected=0 samples_pose_stale=0 '
        f'samples_sensor_fault=0 poses_received={rows} poses_out_of_order=0 pose_losses=0 '
        'restarts=0 model_mismatches=0')


def test_target_adc_mode_with_a_stuck_channel(images, work):
    """Fault handling on both: adc_gyro_x at the rail for 100 rows (the front end faults it
    after 50) and a REF pin out of its window for 20 (faulted at once): same posture, same
    counters."""
    columns = simulate.simulate(SCENARIO, DURATION_S, SEED)
    for name, first, count in (('adc_gyro_x', 500, 100), ('adc_gyro_ref_y', 1200, 20)):
        values = columns[name].copy()
        values[first:first + count] = 0
        columns[name] = values
    session.write_session(work / 'stuck.csv', columns, columns.comments)
    host = subprocess.run([str(HOST_SIM), '--adc', '--input', 'stuck.csv', '--output',
                           'stuck_host.csv'], cwd=work, capture_output=True, text=True,
                          timeout=60)
    assert host.returncode == 0, host.stderr
    target = emu.run(images, ['--adc', '--input', 'stuck.csv', '--output', 'stuck_target.csv'],
                     cwd=work, timeout=120)
    assert target.returncode == 0, target.stderr
    assert 'samples_sensor_fault=71 ' in target.stderr
    assert host.stderr.splitlines()[1].replace('armpose-sim: ', '') \
        == target.stderr.splitlines()[1].replace('armpose-emu: ', '')
    worst = largest_difference((work / 'stuck_host.csv').read_text().splitlines(),
                               (work / 'stuck_target.csv').read_text().splitlines())
    assert worst[0] <= TOLERANCE, f'largest difference {worst[0]:.3g} at {worst[1]}'


def test_target_refuses_bench_in_adc_mode(images, work, session_csv):
    """--bench measures estimator_update alone; the ADC mode runs the whole application (the
    board bench image, below, takes both)."""
    result = emu.run(images, ['--adc', '--bench', '--input', session_csv, '--output',
                              'bench_adc.csv'], cwd=work, timeout=60)
    assert result.returncode == 2
    assert '--bench' in result.stderr and '--adc' in result.stderr
    assert not (work / 'bench_adc.csv').exists()


def test_bench_figures_are_sane(replayed):
    """The counter counted (the run checks it against a loop of known length) and the
    painted stack of estimator_update is within the reserved stack."""
    figures = emu.figures(replayed[2])
    assert figures['m4f_steps_measured'] == int(DURATION_S * 1000)
    assert 1000 < figures['m4f_step_instructions_mean'] <= figures['m4f_step_instructions_max']
    assert figures['m4f_initial_fit_instructions'] > figures['m4f_step_instructions_max']
    assert 0 < figures['m4f_step_stack_bytes'] < figures['m4f_stack_high_water_bytes']
    assert figures['m4f_stack_high_water_bytes'] < figures['m4f_stack_size_bytes']


def test_board_bench_counts_a_frame_of_the_board_loop(images, work, session_csv, replayed,
                                                      replayed_adc):
    """The board bench image in ADC mode writes the ADC mode's posture file, row for row, and
    its figures hold together: app_step costs more than the estimator step alone, the
    receive's timed parts fit inside it, the publish per frame is the two encoders at 1/10
    and 1/100, and the frame is the sum of the three."""
    make(str(BOARD_ELF.relative_to(ROOT)))
    result = emu.run(BOARD_ELF, ['--adc', '--bench', '--quiet', '--input', session_csv,
                                 '--output', 'board.csv'], cwd=work, timeout=120)
    assert result.returncode == 0, result.stderr
    assert (work / 'board.csv').read_text().splitlines() == replayed_adc[1]
    f = emu.figures(result.stdout)
    step = emu.figures(replayed[2])['m4f_step_instructions_mean']
    assert f['m4f_app_steps_measured'] == int(DURATION_S * 1000)
    app = f['m4f_app_step_instructions_mean']
    assert step < app <= f['m4f_app_step_instructions_max']
    receive = f['m4f_can_receive_pose_instructions_mean']
    check = f['m4f_can_receive_frame_check_instructions_mean']
    assert 2 * f['m4f_can_crc8_frame_instructions_mean'] < check
    assert check + f['m4f_can_receive_decode_instructions_mean'] < receive
    publish = f['m4f_can_publish_instructions_per_frame_mean']
    amortised = (f['m4f_can_publish_posture_instructions_mean'] / 10
                 + f['m4f_can_publish_status_instructions_mean'] / 100)
    assert abs(publish - amortised) <= 1
    assert f['m4f_board_frame_instructions_mean'] == app + receive + publish
    assert f['m4f_board_frame_instructions_mean'] <= f['m4f_board_frame_instructions_max']


def test_counter_counts_instructions(images, work):
    result = emu.run(images, ['--calibrate'], cwd=work, timeout=60)
    assert result.returncode == 0, result.stderr
    figures = emu.figures(result.stdout)
    assert figures['calibration_tim2_counts'] == figures['calibration_instructions']
    # SysTick runs from the 168 MHz core clock against 1 ns per instruction: 168 ticks per
    # 1000 instructions on QEMU 7.2, too coarse to count with, but it does run.
    assert 0 < figures['calibration_systick_ticks_per_1000_instructions'] <= 1000


def hex_float(value):
    """value as a C99 hex float, which the target reads back exactly."""
    return value.hex()


def test_formatter_prints_what_printf_prints(images, work):
    """Ties at 9 and 6 decimals, either side of them, negative zero, tiny negatives, the
    largest values in range, floats the estimator could produce, and doubles whose scaled
    value lies between 2^53 and the target's 9e18 limit (where value * 10^9 is no longer
    exact in a double): the shared formatter (replay/number_text) prints what printf
    prints for all of them."""
    rng = random.Random(5)
    values = [0.0, -0.0, 1.0, -1.0, 0.5e-9, 1.5e-9, 2.5e-9, -2.5e-9, 0.0000005, 0.0000015,
              1.2345675, 1.2345665, 2.0000005, -4e-10, -6e-10, 3.141592653589793,
              struct_float(8.99e9), struct_float(-8.99e9),
              123456.0000005, 0.1, 0.7, 1e-300, -1e-300,
              8999999999.0, -8999999999.0, 9007199.254740993, 8999999999999.999]
    for _ in range(300):
        values.append(rng.uniform(2**53, 9e18) / 1e9)  # beyond 2^53 scaled, 9 decimals
        values.append(rng.uniform(2**53, 9e18) / 1e6)  # t beyond 2^53 scaled, 6 decimals
        values.append(rng.uniform(-4.0, 4.0))
        values.append(float(struct_float(rng.uniform(-1.0, 1.0))))
        k = rng.randrange(-10**9, 10**9)
        values.append((k + 0.5) / 1e9)                 # near a tie at 9 decimals
        values.append((k + 0.5) / 1e6)                 # near a tie at 6 decimals
        values.append(rng.randrange(0, 10**7) / 1000.0)  # t of a 1 kHz session
    (work / 'values.txt').write_text(''.join(hex_float(v) + '\n' for v in values))
    result = emu.run(images, ['--format-check', 'values.txt', 'formatted.txt'], cwd=work,
                     timeout=60)
    assert result.returncode == 0, result.stderr
    lines = (work / 'formatted.txt').read_text().splitlines()
    assert len(lines) == len(values)
    for value, line in zip(values, lines):
        nine = f'{value:.9f}' if abs(value) * 1e9 < 9e18 else 'range'
        assert line == f'{nine},{value:.6f}', repr(value)
    # Beyond the range the target refuses the value instead of printing digits.
    (work / 'big.txt').write_text(hex_float(1e10) + '\n')
    result = emu.run(images, ['--format-check', 'big.txt', 'big_out.txt'], cwd=work,
                     timeout=60)
    assert result.returncode == 0
    assert (work / 'big_out.txt').read_text() == 'range,10000000000.000000\n'


def struct_float(value):
    """value rounded to the nearest float32."""
    return struct.unpack('<f', struct.pack('<f', value))[0]


REST = {'gyro_x': '0', 'gyro_y': '0', 'gyro_z': '0',
        'acc_a_x': '0', 'acc_a_y': '0', 'acc_a_z': '9.81',
        'acc_b_x': '0', 'acc_b_y': '0', 'acc_b_z': '9.81',
        'wrist_x': '0.27', 'wrist_y': '0', 'wrist_z': '-0.3',
        'hand_q0': '1', 'hand_q1': '0', 'hand_q2': '0', 'hand_q3': '0'}
COLUMNS = ['t'] + list(REST) + ['note']


def rows(count, overrides=None, columns=COLUMNS):
    lines = ['# a test session', ','.join(columns)]
    for i in range(count):
        values = dict(REST, t=f'{i / 1000:.3f}', note='x')
        values.update((overrides or {}).get(i, {}))
        lines.append(','.join(values[c] for c in columns))
    return lines


BAD_FILES = {
    'not_a_number': '\n'.join(rows(5, {3: {'gyro_y': 'abc'}})) + '\n',
    'empty_value': '\n'.join(rows(5, {2: {'hand_q2': ' '}})) + '\n',
    'missing_column': '\n'.join(rows(3, columns=[c for c in COLUMNS if c != 'wrist_y'])) + '\n',
    'time_not_increasing': '\n'.join(rows(6, {4: {'t': '0.002'}})) + '\n',
    'time_not_finite': '\n'.join(rows(3, {1: {'t': 'nan'}})) + '\n',
    'short_row': '\n'.join(rows(5) + ['0.005,1,2']) + '\n',
    'long_row': '\n'.join(rows(4) + [','.join(['0.005'] + ['0'] * 18)]) + '\n',
    'blank_line_inside': '\n'.join(rows(3) + [''] + rows(5)[5:]) + '\n',
    'comment_after_header': '\n'.join(rows(3) + ['# late']) + '\n',
    'no_header': '# only a comment\n\n',
    'empty': '',
    'truncated': '\n'.join(rows(4)) + '\n0.004,0,0',
    'duplicate_column': '\n'.join(rows(2, columns=COLUMNS + ['gyro_x'])) + '\n',
}


ADC_REST = {name: '8274' for name in simulate.ADC_COLUMNS}
ADC_COLUMNS = ['t', 'wrist_x', 'wrist_y', 'wrist_z', 'hand_q0', 'hand_q1', 'hand_q2',
               'hand_q3'] + list(simulate.ADC_COLUMNS) + ['note']


def adc_rows(count, overrides=None, columns=ADC_COLUMNS):
    """An ADC-mode session: pose and counts, no SI sensor columns."""
    lines = ['# an ADC test session', ','.join(columns)]
    for i in range(count):
        values = dict(REST, **ADC_REST, t=f'{i / 1000:.3f}', note='x')
        values.update((overrides or {}).get(i, {}))
        lines.append(','.join(values[c] for c in columns))
    return lines


ADC_BAD_FILES = {
    'adc_missing_column': '\n'.join(
        adc_rows(3, columns=[c for c in ADC_COLUMNS if c != 'adc_acc_b_y'])) + '\n',
    'adc_si_file': '\n'.join(rows(3)) + '\n',
    'adc_fraction': '\n'.join(adc_rows(5, {3: {'adc_gyro_z': '8274.5'}})) + '\n',
    'adc_exponent': '\n'.join(adc_rows(5, {2: {'adc_acc_a_x2': '8.274e3'}})) + '\n',
    'adc_negative': '\n'.join(adc_rows(5, {4: {'adc_gyro_ref_z': '-1'}})) + '\n',
    'adc_too_large': '\n'.join(adc_rows(2, {1: {'adc_acc_a_x': '4294967296'}})) + '\n',
    'adc_not_a_number': '\n'.join(adc_rows(2, {1: {'adc_acc_a_x': 'x1'}})) + '\n',
    'adc_empty_count': '\n'.join(adc_rows(2, {0: {'adc_acc_a_y': ''}})) + '\n',
    'adc_negative_time': '\n'.join(adc_rows(3, {0: {'t': '-0.001'}})) + '\n',
    'adc_time_beyond_clock': '\n'.join(adc_rows(3, {2: {'t': '9.1e9'}})) + '\n',
    'adc_short_row': '\n'.join(adc_rows(3) + ['0.003,1,2']) + '\n',
}


def compare_failures(images, work, name, text, mode_args):
    path = work / f'{name}.csv'
    path.write_text(text, newline='')
    host = subprocess.run([str(HOST_SIM), *mode_args, '--input', path.name, '--output',
                           'bad_host.csv'], cwd=work, capture_output=True, text=True,
                          timeout=60)
    target = emu.run(images, [*mode_args, '--input', path.name, '--output', f'{name}_out.csv'],
                     cwd=work, timeout=60)
    assert host.returncode == 1
    assert target.returncode == 1, target.stderr
    assert not (work / f'{name}_out.csv').exists()
    assert not (work / f'{name}_out.csv.tmp').exists()
    assert path.name in target.stderr
    assert target.stderr.replace('armpose-emu: ', '') == host.stderr.replace('armpose-sim: ', '')
    return target.stderr


@pytest.mark.parametrize('name', sorted(BAD_FILES))
def test_bad_session_fails_with_the_hosts_message(images, work, name):
    """Exit status 1, no output left behind, and the host's message word for word:
    "armpose-sim: NAME:LINE: ..." and "armpose-emu: NAME:LINE: ..."."""
    compare_failures(images, work, name, BAD_FILES[name], [])


@pytest.mark.parametrize('name', sorted(ADC_BAD_FILES))
def test_bad_adc_session_fails_with_the_hosts_message(images, work, name):
    """The same in ADC mode, with its own column rules (counts, the frame clock)."""
    message = compare_failures(images, work, name, ADC_BAD_FILES[name], ['--adc'])
    assert 'column' in message or 'fields' in message


def test_target_adc_mode_accepts_what_the_host_accepts(images, work):
    """An ADC-mode session without SI columns, CRLF, blanks around counts, leading zeros,
    bad SI values in columns the mode does not read: the same rows on both."""
    lines = adc_rows(6, {1: {'adc_gyro_x': ' 008274\t'}, 2: {'gyro_x': 'not-read'},
                         4: {'t': '0.0045'}}, columns=ADC_COLUMNS + ['gyro_x'])
    text = '\r\n'.join(lines) + '\r\n'
    (work / 'adc_odd.csv').write_text(text, newline='')
    host = subprocess.run([str(HOST_SIM), '--adc', '--input', 'adc_odd.csv', '--output',
                           'adc_odd_host.csv'], cwd=work, capture_output=True, text=True,
                          timeout=60)
    assert host.returncode == 0, host.stderr
    result = emu.run(images, ['--adc', '--input', 'adc_odd.csv', '--output', 'adc_odd_target.csv'],
                     cwd=work, timeout=60)
    assert result.returncode == 0, result.stderr
    host_rows = (work / 'adc_odd_host.csv').read_text().splitlines()
    target_rows = (work / 'adc_odd_target.csv').read_text().splitlines()
    assert len(target_rows) == len(host_rows) == 7
    for h, t in zip(host_rows[1:], target_rows[1:]):
        hf, tf = h.split(','), t.split(',')
        assert tf[0] == hf[0] and tf[23] == hf[23]
        assert max(abs(float(a) - float(b)) for a, b in zip(hf[1:23], tf[1:23])) <= TOLERANCE
    assert host.stderr.splitlines()[1].replace('armpose-sim: ', '') \
        == result.stderr.splitlines()[1].replace('armpose-emu: ', '')


def test_target_accepts_what_the_host_accepts(images, work):
    """CRLF line ends, a byte order mark, blanks around fields, blank lines at the end, inf
    and nan sensor values (rejected samples, not file errors), numbers beyond the usual
    %.9g form (hex, 25 significant digits), extra columns, a line far longer than the
    target's 512-byte buffer."""
    lines = rows(6, {1: {'gyro_y': '0x1p-3', 'gyro_z': '-1.234567890123456789012345e-3'},
                     2: {'gyro_x': 'nan'}, 3: {'acc_b_z': '-inf'}, 4: {'wrist_x': ' 0.27\t'},
                     5: {'note': 'n' * 5000}})
    text = '\ufeff' + '\r\n'.join(lines) + '\r\n\r\n\n'
    (work / 'odd.csv').write_bytes(text.encode('utf-8'))
    subprocess.run([str(HOST_SIM), '--input', 'odd.csv', '--output', 'odd_host.csv', '--quiet'],
                   cwd=work, check=True, timeout=60)
    result = emu.run(images, ['--input', 'odd.csv', '--output', 'odd_target.csv'], cwd=work,
                     timeout=60)
    assert result.returncode == 0, result.stderr
    assert '6 samples, 2 rejected' in result.stderr
    host = (work / 'odd_host.csv').read_text().splitlines()
    target = (work / 'odd_target.csv').read_text().splitlines()
    assert len(target) == len(host) == 7
    for h, t in zip(host[1:], target[1:]):
        hf, tf = h.split(','), t.split(',')
        assert tf[0] == hf[0] and tf[23] == hf[23]
        assert max(abs(float(a) - float(b)) for a, b in zip(hf[1:23], tf[1:23])) <= TOLERANCE


def test_missing_input_is_an_error_exit(images, work):
    result = emu.run(images, ['--input', 'does_not_exist.csv', '--output', 'x.csv'],
                     cwd=work, timeout=60)
    assert result.returncode == 1
    assert 'does_not_exist.csv' in result.stderr
    assert not os.path.exists(work / 'x.csv')


def test_fault_ends_the_emulation(images, work):
    """A bus fault is reported (exception, pc, fault status) and ends the run with status
    3: a crashing image fails the test at once instead of hanging until the timeout."""
    result = emu.run(images, ['--fault-test'], cwd=work, timeout=60)
    assert result.returncode == 3
    assert re.search(r'fault: exception 0x00000005 .* bfar 0x60000000', result.stderr)
