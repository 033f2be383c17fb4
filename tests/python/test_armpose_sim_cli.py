"""armpose-sim command line: options, exit codes, error messages, and that a failed run
leaves no output behind; the ADC mode (--adc) against the SI mode on a simulated session.
Runs the sanitized build (env ARMPOSE_SIM overrides the path)."""
import math
import os
import signal
import subprocess
import time

import numpy as np
import pytest

from armpose import session as session_io, simulate

REPO = os.path.normpath(os.path.join(os.path.dirname(__file__), '..', '..'))
# Absolute: some tests run the binary from another working directory.
SIM = os.path.abspath(os.environ.get('ARMPOSE_SIM')
                      or os.path.join(REPO, 'build', 'host-san', 'armpose-sim'))

REQUIRED = ['t', 'gyro_x', 'gyro_y', 'gyro_z', 'acc_a_x', 'acc_a_y', 'acc_a_z',
            'acc_b_x', 'acc_b_y', 'acc_b_z', 'wrist_x', 'wrist_y', 'wrist_z',
            'hand_q0', 'hand_q1', 'hand_q2', 'hand_q3']
POSTURE_HEADER = ('t,qs0,qs1,qs2,qs3,qe0,qe1,qe2,qe3,qw0,qw1,qw2,qw3,'
                  'theta1,theta2,theta3,theta4,theta5,theta6,theta7,bias_x,bias_y,bias_z,flags')
FLAG_INPUT_REJECTED = 64

# Arm hanging at rest, elbow at 90 degrees: both accelerometers read +g along z, the wrist
# is l_f forward of the elbow.
REST = {'gyro_x': '0', 'gyro_y': '0', 'gyro_z': '0',
        'acc_a_x': '0', 'acc_a_y': '0', 'acc_a_z': '9.81',
        'acc_b_x': '0', 'acc_b_y': '0', 'acc_b_z': '9.81',
        'wrist_x': '0.27', 'wrist_y': '0', 'wrist_z': '-0.3',
        'hand_q0': '1', 'hand_q1': '0', 'hand_q2': '0', 'hand_q3': '0'}


@pytest.fixture(scope='module', autouse=True)
def binary():
    if not os.access(SIM, os.X_OK):
        pytest.fail(f'{SIM} not built: run `make {os.path.relpath(SIM, REPO)}` '
                    '(or set ARMPOSE_SIM)')


def session_text(times, columns=None, overrides=None, comments=('armpose test session',)):
    """CSV text with one REST row per time; overrides maps row index -> {column: text}."""
    columns = columns or REQUIRED
    lines = [f'# {c}' for c in comments] + [','.join(columns)]
    for i, t in enumerate(times):
        values = dict(REST, t=t, note='x', adc_gyro_x='8243')
        values.update((overrides or {}).get(i, {}))
        lines.append(','.join(values[c] for c in columns))
    return '\n'.join(lines) + '\n'


def run(*args, stdin=None):
    return subprocess.run([SIM, *args], capture_output=True, text=True, input=stdin,
                          timeout=60)


def write(path, text):
    path.write_text(text, encoding='utf-8', newline='')
    return str(path)


def leftovers(directory, keep):
    """Files in directory other than the ones the test created itself."""
    return sorted(set(os.listdir(directory)) - set(keep))


# --- success -------------------------------------------------------------------------------

def test_help_documents_every_option():
    result = run('--help')
    assert result.returncode == 0
    assert result.stderr == ''
    for option in ('--input', '--output', '--upper-arm', '--forearm', '--accel-a',
                   '--accel-b', '--sensor-filter-hz', '--no-gate', '--handle-offset',
                   '--adc', '--quiet', '--help'):
        assert option in result.stdout
    for default in ('0.3 m', '0.27 m', '0.1 m', '0.22 m', '50,40 Hz'):
        assert default in result.stdout
    assert 'Exit status' in result.stdout
    assert 'ADC mode (--adc)' in result.stdout
    for column in simulate.ADC_COLUMNS:
        assert column in result.stdout
    assert run('-h').stdout == result.stdout


def test_tiny_session_gives_one_row_per_sample(tmp_path):
    times = ['0', '0.001', '0.002', '0.0035', '0.004']
    # Reordered columns and extra ones, as the simulator writes them.
    columns = ['note', 'hand_q3', 't'] + [c for c in REQUIRED if c not in ('t', 'hand_q3')] \
        + ['adc_gyro_x']
    session = write(tmp_path / 'session.csv', session_text(times, columns))
    output = tmp_path / 'posture.csv'
    result = run('--input', session, '--output', str(output))
    assert result.returncode == 0, result.stderr
    lines = output.read_text().splitlines()
    assert lines[0] == POSTURE_HEADER
    assert len(lines) == 1 + len(times)
    for line, t in zip(lines[1:], times):
        fields = line.split(',')
        assert len(fields) == 24
        assert fields[0] == f'{float(t):.6f}'
        for field in fields[1:23]:
            assert len(field.split('.')[1]) == 9
            float(field)
        assert int(fields[23]) & FLAG_INPUT_REJECTED == 0
    assert result.stderr.startswith('armpose-sim: 5 samples, 0 rejected, 0 gyro-only')
    assert leftovers(tmp_path, ['session.csv', 'posture.csv']) == []


def test_quiet_and_equals_form(tmp_path):
    session = write(tmp_path / 's.csv', session_text(['0', '0.001']))
    output = tmp_path / 'p.csv'
    result = run(f'--input={session}', f'--output={output}', '--quiet', '--upper-arm=0.3',
                 '--sensor-filter-hz=0,0', '--no-gate', '--handle-offset', '1,0,0,0')
    assert result.returncode == 0, result.stderr
    assert result.stderr == ''
    assert len(output.read_text().splitlines()) == 3


def test_crlf_session(tmp_path):
    session = write(tmp_path / 's.csv', session_text(['0', '0.001']).replace('\n', '\r\n'))
    output = tmp_path / 'p.csv'
    result = run('--input', session, '--output', str(output), '--quiet')
    assert result.returncode == 0, result.stderr
    assert len(output.read_text().splitlines()) == 3


def test_non_finite_sample_is_flagged_not_an_error(tmp_path):
    session = write(tmp_path / 's.csv',
                    session_text(['0', '0.001', '0.002'], overrides={1: {'gyro_y': 'nan'}}))
    output = tmp_path / 'p.csv'
    result = run('--input', session, '--output', str(output))
    assert result.returncode == 0, result.stderr
    rows = [line.split(',') for line in output.read_text().splitlines()[1:]]
    assert [int(r[23]) & FLAG_INPUT_REJECTED for r in rows] == [0, FLAG_INPUT_REJECTED, 0]
    assert 'nan' not in output.read_text()
    assert '3 samples, 1 rejected' in result.stderr


def test_header_only_session(tmp_path):
    session = write(tmp_path / 's.csv', session_text([]))
    output = tmp_path / 'p.csv'
    result = run('--input', session, '--output', str(output))
    assert result.returncode == 0, result.stderr
    assert output.read_text() == POSTURE_HEADER + '\n'
    assert '0 samples' in result.stderr


def test_existing_output_is_replaced_on_success(tmp_path):
    session = write(tmp_path / 's.csv', session_text(['0']))
    output = tmp_path / 'p.csv'
    output.write_text('old\n')
    assert run('--input', session, '--output', str(output), '--quiet').returncode == 0
    assert output.read_text().startswith(POSTURE_HEADER)


def test_output_gets_ordinary_permissions(tmp_path):
    """The temporary file is created 0600; the renamed output must follow the umask."""
    session = write(tmp_path / 's.csv', session_text(['0']))
    output = tmp_path / 'p.csv'
    result = subprocess.run([SIM, '--input', session, '--output', str(output), '--quiet'],
                            capture_output=True, text=True, timeout=60,
                            preexec_fn=lambda: os.umask(0o022))
    assert result.returncode == 0, result.stderr
    assert output.stat().st_mode & 0o777 == 0o644


def test_stdin_to_stdout():
    result = run('--input', '-', '--output', '-', '--quiet', stdin=session_text(['0', '1e-3']))
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == POSTURE_HEADER
    assert [line.split(',')[0] for line in lines[1:]] == ['0.000000', '0.001000']


# --- data errors: exit 1, FILE:LINE in the message, no output --------------------------------

def data_error(tmp_path, text, expected_message, *options):
    session = write(tmp_path / 'session.csv', text)
    output = tmp_path / 'posture.csv'
    result = run('--input', session, '--output', str(output), *options)
    assert result.returncode == 1, result.stderr
    assert result.stderr == f'armpose-sim: {session}:{expected_message}\n'
    assert not output.exists()
    assert leftovers(tmp_path, ['session.csv']) == []
    return result


def test_missing_column(tmp_path):
    columns = [c for c in REQUIRED if c != 'acc_b_z']
    data_error(tmp_path, session_text(['0'], columns, comments=('a', 'b')),
               "3: missing column 'acc_b_z'")


def test_non_numeric_field_names_line_and_column(tmp_path):
    text = session_text(['0', '0.001', '0.002'], overrides={2: {'gyro_y': 'abc'}})
    data_error(tmp_path, text, "5: column 'gyro_y': not a number: \"abc\"")


def test_non_increasing_time(tmp_path):
    data_error(tmp_path, session_text(['0.118', '0.119', '0.119']),
               '5: t=0.119 does not increase (previous 0.119)')


def test_wrong_field_count(tmp_path):
    text = session_text(['0', '0.001']) + '0.002,1,2\n'
    data_error(tmp_path, text, '5: 3 fields, the header has 17')


def test_empty_file(tmp_path):
    session = write(tmp_path / 'session.csv', '')
    output = tmp_path / 'posture.csv'
    result = run('--input', session, '--output', str(output))
    assert result.returncode == 1
    assert result.stderr == f'armpose-sim: {session}: empty file: no header row\n'
    assert not output.exists()


def test_error_keeps_the_previous_output(tmp_path):
    """A failed run must not clobber an earlier good result, nor leave a partial file."""
    rows = [f'{0.001 * i:.3f}' for i in range(5000)]
    text = session_text(rows, overrides={4999: {'hand_q2': '0.0.1'}})
    session = write(tmp_path / 'session.csv', text)
    output = tmp_path / 'posture.csv'
    output.write_text('previous result\n')
    result = run('--input', session, '--output', str(output))
    assert result.returncode == 1
    assert f"{session}:5002: column 'hand_q2': not a number" in result.stderr
    assert output.read_text() == 'previous result\n'
    assert leftovers(tmp_path, ['session.csv', 'posture.csv']) == []


def test_write_error_is_reported(tmp_path):
    """Disk full: the data does not fit, and the run must say so instead of exiting 0."""
    if not os.path.exists('/dev/full'):
        pytest.skip('no /dev/full')
    session = write(tmp_path / 's.csv', session_text(['0', '0.001']))
    with open('/dev/full', 'w') as full:
        result = subprocess.run([SIM, '--input', session, '--output', '-'], stdout=full,
                                stderr=subprocess.PIPE, text=True, timeout=60)
    assert result.returncode == 1
    assert result.stderr == 'armpose-sim: <stdout>: write error: No space left on device\n'


def test_missing_input_file(tmp_path):
    output = tmp_path / 'p.csv'
    result = run('--input', str(tmp_path / 'nope.csv'), '--output', str(output))
    assert result.returncode == 1
    assert 'nope.csv' in result.stderr and 'No such file' in result.stderr
    assert not output.exists()


def test_output_directory_missing(tmp_path):
    session = write(tmp_path / 's.csv', session_text(['0']))
    result = run('--input', session, '--output', str(tmp_path / 'no' / 'p.csv'))
    assert result.returncode == 1
    assert 'cannot create' in result.stderr


# --- usage errors: exit 2 -------------------------------------------------------------------

@pytest.mark.parametrize('args, message', [
    (['--bogus'], "unknown option '--bogus'"),
    (['--upper-arm'], '--upper-arm needs a value'),
    (['--upper-arm', 'abc'], "--upper-arm: not a finite number: 'abc'"),
    (['--forearm', 'nan'], "--forearm: not a finite number: 'nan'"),
    (['--accel-a', 'inf'], "--accel-a: not a finite number: 'inf'"),
    (['--accel-b', '1e39'], "--accel-b: not a finite number: '1e39'"),
    (['--accel-b', '0.2m'], "--accel-b: not a finite number: '0.2m'"),
    (['--accel-b', ''], "--accel-b: not a finite number: ''"),
    (['--sensor-filter-hz', '50'], '--sensor-filter-hz: expected two finite numbers'),
    (['--sensor-filter-hz', '50,x'], '--sensor-filter-hz: expected two finite numbers'),
    (['--sensor-filter-hz', '50,40,1'], '--sensor-filter-hz: expected two finite numbers'),
    (['--handle-offset', '1,0,0'], '--handle-offset: expected four finite numbers'),
    (['--handle-offset', '1,0,0,nan'], '--handle-offset: expected four finite numbers'),
    (['--mount', '1,0,0'], '--mount: expected four finite numbers'),
    (['--shoulder', '0,0'], '--shoulder: expected three finite numbers'),
    (['--accel-a-pos', '0,0,inf'], '--accel-a-pos: expected three finite numbers'),
    (['--accel-b-pos', '0,x,-0.2'], '--accel-b-pos: expected three finite numbers'),
    (['--quiet=1'], '--quiet takes no value'),
    (['--adc=1'], '--adc takes no value'),
    (['--quiet', '--quiet'], '--quiet given more than once'),
    (['stray'], "unexpected argument 'stray'"),
])
def test_bad_options(tmp_path, args, message):
    session = write(tmp_path / 'session.csv', session_text(['0']))
    output = tmp_path / 'posture.csv'
    result = run('--input', session, '--output', str(output), *args)
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith('armpose-sim: ' + message), result.stderr
    assert "Try 'armpose-sim --help'" in result.stderr
    assert not output.exists()
    assert leftovers(tmp_path, ['session.csv']) == []


# The option as the user gave it (its value as parsed), the estimator_config_t member and
# the rule it breaks; an option not given says so, with the value used.
BETWEEN = 'must lie between the shoulder and the elbow (z within [-upper_arm_m, 0])'
BAD_CONFIGURATIONS = [
    (['--upper-arm', '0x10'], '--upper-arm 16: upper_arm_m must be within [0.1, 0.6] m'),
    (['--upper-arm', '-0.3'], '--upper-arm -0.3: upper_arm_m must be within [0.1, 0.6] m'),
    (['--forearm', '0.6000001'],
     '--forearm 0.6000001: forearm_m must be within [0.1, 0.6] m'),
    (['--accel-a', '0.5'], '--accel-a 0.5: accel_a_m ' + BETWEEN),
    (['--accel-a', '0.1', '--accel-b', '0.1'],
     '--accel-b 0.1: accel_b_m must be at least 1 mm from accel_a_m along the humeral axis'),
    (['--upper-arm', '0.15'],
     '--accel-b (not given, 0.22): accel_b_m ' + BETWEEN),
    (['--handle-offset', '2,0,0,0'],
     '--handle-offset 2,0,0,0: handle_offset must be a unit quaternion '
     '(norm within 1e-3 of 1)'),
]
SI_BAD_CONFIGURATIONS = [
    (['--accel-a-pos', '0.2,0,-0.1'],
     '--accel-a-pos 0.2,0,-0.1: accel_a_m must be within 0.15 m of the humeral axis'),
    (['--accel-b-pos', '0,0,0.05'], '--accel-b-pos 0,0,0.05: accel_b_m ' + BETWEEN),
    (['--shoulder', '2,0,0'],
     "--shoulder 2,0,0: shoulder_m must be within 1 m of the robot's origin"),
    (['--mount', '0.9,0,0,0'],
     '--mount 0.9,0,0,0: mount must be a unit quaternion (norm within 1e-3 of 1)'),
    (['--sensor-filter-hz', '-1,40'], '--sensor-filter-hz -1,40: accel_filter_hz must be 0 '
                                      '(no filter) or within [1, 10000] Hz'),
    (['--sensor-filter-hz', '50,0.5'], '--sensor-filter-hz 50,0.5: gyro_filter_hz must be 0 '
                                       '(no filter) or within [1, 10000] Hz'),
]


# --sensor-filter-hz is refused with --adc (test_adc_bad_options): the SI mode only.
@pytest.mark.parametrize('mode, args, rule',
                         [([], a, r) for a, r in BAD_CONFIGURATIONS + SI_BAD_CONFIGURATIONS]
                         + [(['--adc'], a, r) for a, r in BAD_CONFIGURATIONS])
def test_bad_configuration_names_the_option_and_the_rule(tmp_path, mode, args, rule):
    session = write(tmp_path / 'session.csv',
                    adc_session_text(['0']) if mode else session_text(['0']))
    output = tmp_path / 'posture.csv'
    result = run(*mode, '--input', session, '--output', str(output), *args)
    assert result.returncode == 2, result.stderr
    assert result.stderr == (f'armpose-sim: invalid configuration: {rule}\n'
                             "Try 'armpose-sim --help'.\n")
    assert leftovers(tmp_path, ['session.csv']) == []


def test_fixed_point_build_names_its_own_limits(tmp_path):
    """The fixed-point build adds the limits of its formats to the common rules: accelerometers
    0.2 and 0.21 m from the shoulder are fine in float, beyond the Q format in fixed point."""
    fixed = os.path.abspath(os.environ.get('ARMPOSE_SIM_FIXED')
                            or os.path.join(REPO, 'build', 'host-fixed-san', 'armpose-sim'))
    if not os.access(fixed, os.X_OK):
        pytest.fail(f'{fixed} not built: run `make ARITH=fixed {os.path.relpath(fixed, REPO)}` '
                    '(or set ARMPOSE_SIM_FIXED)')
    session = write(tmp_path / 'session.csv', session_text(['0']))
    args = ['--input', session, '--output', str(tmp_path / 'p.csv'), '--quiet',
            '--accel-a', '0.2', '--accel-b', '0.21']
    assert run(*args).returncode == 0
    result = subprocess.run([fixed, *args], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith('armpose-sim: invalid configuration: --accel-b 0.21: '
                                    'accel_b_m must be at least 1/16 of ')
    assert result.stderr.splitlines()[0].endswith('(fixed point)')


@pytest.mark.parametrize('args, message', [
    ([], '--input is required'),
    (['--input', 'x.csv'], '--output is required'),
    (['--output', 'y.csv'], '--input is required'),
])
def test_required_options(args, message):
    result = run(*args)
    assert result.returncode == 2
    assert result.stderr.startswith('armpose-sim: ' + message)


def test_interrupted_run_leaves_no_temporary_file(tmp_path):
    """SIGTERM while the output is being written: the temporary file is removed."""
    output = tmp_path / 'posture.csv'
    process = subprocess.Popen([SIM, '--input', '-', '--output', str(output)],
                               stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, cwd=tmp_path)
    try:
        # More than the reader's first chunk, so the header is parsed and the temporary
        # output created while the input pipe stays open.
        text = session_text([f'{0.001 * i:.3f}' for i in range(30000)])
        process.stdin.write(text.encode())
        process.stdin.flush()
        deadline = time.monotonic() + 30
        while not any(name.startswith('posture.csv.tmp') for name in os.listdir(tmp_path)):
            assert time.monotonic() < deadline, 'temporary output never appeared'
            time.sleep(0.01)
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        process.stdin.close()
        process.stderr.close()
    assert process.returncode == -signal.SIGTERM
    assert os.listdir(tmp_path) == []


# --- ADC mode (--adc) ------------------------------------------------------------------------

POSE = ['t', 'wrist_x', 'wrist_y', 'wrist_z', 'hand_q0', 'hand_q1', 'hand_q2', 'hand_q3']
ADC_COLUMNS = list(simulate.ADC_COLUMNS)
# REST in counts (sums of 4): 0 g reads 2.5 V, 1 g 3.5 V, through the 2:3 divider into a
# 3.3 V 12-bit ADC; the gyros at rest read their 2.5 V REF.
ADC_REST = dict(zip(ADC_COLUMNS, ['8274', '8274', '11584', '8274', '8274', '8274', '11584',
                                  '8274', '8274', '8274', '8274', '8274', '8274', '8274']))
# One count of a sum is 1/4 LSB of the mean code: 3.3 V / 4096 / (2/3) / 4 = 0.302 mV of
# sensor output, 0.302 mg at 1 V/g. Along a horizontal axis that tilts gravity by 3.0e-4
# rad, and the joint angles follow the attitude about one to one.
ONE_COUNT_TILT_RAD = 3.3 / 4096 / (2 / 3) / 4


def adc_session_text(times, columns=None, overrides=None):
    """An ADC-mode session (pose and counts only) with one rest row per time."""
    columns = columns or POSE + ADC_COLUMNS
    lines = ['# armpose ADC test session', ','.join(columns)]
    for i, t in enumerate(times):
        values = dict(REST, **ADC_REST, t=t)
        values.update((overrides or {}).get(i, {}))
        lines.append(','.join(values[c] for c in columns))
    return '\n'.join(lines) + '\n'


@pytest.fixture(scope='module')
def simulated(tmp_path_factory):
    """A 3 s fast session with datasheet noise, ADC counts and SI columns from the same
    conversions; and the SI mode's posture for it."""
    directory = tmp_path_factory.mktemp('adc')
    columns = simulate.simulate('fast', 3.0, 2)
    path = directory / 'session.csv'
    session_io.write_session(path, columns, columns.comments)
    si = directory / 'si.csv'
    result = run('--input', str(path), '--output', str(si), '--quiet')
    assert result.returncode == 0, result.stderr
    return columns, path, session_io.read_posture(si)


def posture_is_finite(path):
    posture = session_io.read_posture(path)
    for name in session_io.POSTURE_COLUMNS:
        assert np.all(np.isfinite(posture[name])), name
    return posture


def test_adc_mode_matches_the_si_mode(simulated, tmp_path):
    """The session's SI columns are the simulator's float64 decode of the very counts the
    ADC mode feeds the board application, so the two modes see the same quantised
    measurement: they differ only in the decoding arithmetic (the front end in float, the
    SI text %.9g then float) and in dt (integer microseconds against a double difference),
    a few float ulps per sample. Measured over fast seeds 1-2, wall 1 and slow 2 (20 s):
    worst joint RMS difference 1.5e-6 rad, largest 6.6e-6 rad, flags identical. The bound is
    a tenth of the tilt one count of a sum causes (3.0e-4 rad): a decoder a single count off
    on one axis (a wrong zero, divider or the code's half-LSB centre, worth two counts),
    would exceed it, the float-against-double noise is 20 times below it."""
    columns, path, si = simulated
    output = tmp_path / 'adc.csv'
    result = run('--adc', '--input', str(path), '--output', str(output))
    assert result.returncode == 0, result.stderr
    rows = len(columns['t'])
    lines = output.read_text().splitlines()
    assert lines[0] == POSTURE_HEADER
    assert len(lines) == rows + 1
    adc = posture_is_finite(output)
    assert np.array_equal(adc['t'], si['t'])
    assert np.array_equal(adc['flags'], si['flags'])
    worst = max(math.sqrt(np.mean((adc[f'theta{i}'] - si[f'theta{i}']) ** 2))
                for i in range(1, 8))
    assert worst <= ONE_COUNT_TILT_RAD / 10, f'worst joint RMS difference {worst:.3g} rad'
    summary = result.stderr.splitlines()
    assert len(summary) == 2, result.stderr
    assert summary[0].startswith(f'armpose-sim: {rows} samples, 0 rejected, ')
    assert summary[1] == (
        f'armpose-sim: app: state=tracking faults=none frames={rows} frames_lost=0 '
        'frames_out_of_order=0 samples_rejected=0 samples_pose_stale=0 '
        f'samples_sensor_fault=0 poses_received={rows} poses_out_of_order=0 pose_losses=0 '
        'restarts=0 model_mismatches=0')
    assert leftovers(tmp_path, ['adc.csv']) == []


# Rows the application counts as a sensor fault while the channel is stuck for 100 rows:
# after the front end's 50-sample rail window, at once for a REF pin (its plausibility
# window), never for a redundant x chip (its partner carries on: redundancy lost only).
STUCK_FAULT_ROWS = {'adc_acc_a_y': 51, 'adc_acc_b_x2': 0, 'adc_gyro_x': 51,
                    'adc_gyro_ref_z': 100}


@pytest.mark.parametrize('column', sorted(STUCK_FAULT_ROWS))
def test_adc_rail_stuck_channel(simulated, tmp_path, column):
    """One channel at the bottom rail for 100 rows: the front end faults it, the application
    reports the sensor fault and keeps estimating without that channel, and recovers when it
    reads again."""
    columns, _, _ = simulated
    stuck = dict(columns)
    counts = np.array(columns[column])
    counts[1000:1100] = 0
    stuck[column] = counts
    path = tmp_path / 'stuck.csv'
    session_io.write_session(path, stuck, columns.comments)
    output = tmp_path / 'posture.csv'
    result = run('--adc', '--input', str(path), '--output', str(output))
    assert result.returncode == 0, result.stderr
    posture = posture_is_finite(output)
    assert len(posture['t']) == len(columns['t'])
    faults = int(result.stderr.split('samples_sensor_fault=')[1].split()[0])
    assert faults == STUCK_FAULT_ROWS[column], result.stderr
    assert 'app: state=tracking faults=none' in result.stderr
    # Redundancy or not, the posture stays on the arm: nowhere off by more than a few
    # degrees (gyro-only through the fault) and the same as before the fault in the end.
    si = simulated[2]
    difference = max(np.max(np.abs(posture[f'theta{i}'] - si[f'theta{i}'])) for i in range(1, 8))
    assert difference < np.deg2rad(5.0)
    late = posture['t'] >= 2.5
    assert max(np.max(np.abs(posture[f'theta{i}'][late] - si[f'theta{i}'][late]))
               for i in range(1, 8)) < np.deg2rad(0.5)


def test_adc_tiny_session_without_si_columns(tmp_path):
    """A board recording has no SI columns: not needed with --adc."""
    times = ['0', '0.001', '0.002', '0.0035', '0.004']
    session = write(tmp_path / 's.csv', adc_session_text(times))
    output = tmp_path / 'p.csv'
    result = run('--adc', '--input', session, '--output', str(output), '--quiet')
    assert result.returncode == 0, result.stderr
    assert result.stderr == ''
    lines = output.read_text().splitlines()
    assert len(lines) == 1 + len(times)
    assert [line.split(',')[0] for line in lines[1:]] == [f'{float(t):.6f}' for t in times]
    assert all(int(line.split(',')[23]) & FLAG_INPUT_REJECTED == 0 for line in lines[1:])


def test_adc_geometry_options_reach_the_application(tmp_path):
    session = write(tmp_path / 's.csv', adc_session_text(['0', '0.001', '0.002']))

    def last_row(*options):
        output = tmp_path / 'p.csv'
        result = run('--adc', '--input', session, '--output', str(output), '--quiet', *options)
        assert result.returncode == 0, result.stderr
        return [float(v) for v in output.read_text().splitlines()[-1].split(',')]

    default = last_row()
    # theta4 (column 17) from |wrist| with l_u and l_f; qw (columns 10-13) after the offset.
    assert last_row('--forearm', '0.28')[16] != default[16]
    assert last_row('--upper-arm=0.31')[16] != default[16]
    assert last_row('--handle-offset', '0,1,0,0')[9:13] != default[9:13]
    # The accelerometer distances only matter in motion; test_adc_bad_options shows they
    # reach the settings' validation.


def test_adc_missing_column(tmp_path):
    columns = [c for c in POSE + ADC_COLUMNS if c != 'adc_gyro_ref_y']
    data_error(tmp_path, adc_session_text(['0'], columns),
               "2: missing column 'adc_gyro_ref_y'", '--adc')


def test_adc_si_only_session_names_every_adc_column(tmp_path):
    result = data_error(tmp_path, session_text(['0']),
                        "2: missing columns 'adc_acc_a_x', " + ', '.join(
                            f"'{c}'" for c in ADC_COLUMNS[1:]), '--adc')
    assert 'gyro_x' not in result.stderr.replace('adc_gyro_x', '')


@pytest.mark.parametrize('count', ['2048.5', '2048.0', '1e3', '0x800'])
def test_adc_non_integer_count(tmp_path, count):
    text = adc_session_text(['0', '0.001', '0.002'], overrides={1: {'adc_acc_b_z': count}})
    data_error(tmp_path, text,
               f"4: column 'adc_acc_b_z': not a count (0..4294967295, digits only): \"{count}\"",
               '--adc')


@pytest.mark.parametrize('count', ['-3', '-0'])
def test_adc_negative_count(tmp_path, count):
    text = adc_session_text(['0', '0.001'], overrides={1: {'adc_gyro_y': count}})
    data_error(tmp_path, text,
               f"4: column 'adc_gyro_y': not a count (0..4294967295, digits only): \"{count}\"",
               '--adc')


def test_adc_count_beyond_32_bits(tmp_path):
    text = adc_session_text(['0', '0.001'], overrides={0: {'adc_acc_a_x': '4294967296'}})
    data_error(tmp_path, text, "3: column 'adc_acc_a_x': not a count (0..4294967295, digits "
               "only): \"4294967296\"", '--adc')


def test_adc_count_not_a_number(tmp_path):
    text = adc_session_text(['0'], overrides={0: {'adc_gyro_ref_x': 'abc'}})
    data_error(tmp_path, text, "3: column 'adc_gyro_ref_x': not a number: \"abc\"", '--adc')


@pytest.mark.parametrize('t', ['-0.001', '9007199254.740993', '1e300'])
def test_adc_time_out_of_the_frame_clock(tmp_path, t):
    text = adc_session_text(['-1', t] if t == '-0.001' else ['0', t])
    line = 3 if t == '-0.001' else 4
    shown = '-1' if t == '-0.001' else t
    data_error(tmp_path, text, f"{line}: column 't': ADC mode needs 0 <= t < 2^53 us, got {shown}",
               '--adc')


def test_si_mode_ignores_bad_adc_values(tmp_path):
    """Without --adc the adc_* columns are ignored columns, as before."""
    session = write(tmp_path / 's.csv', session_text(
        ['-0.5', '0'], REQUIRED + ['adc_gyro_x'], overrides={0: {'adc_gyro_x': '-1.5'}}))
    output = tmp_path / 'p.csv'
    assert run('--input', session, '--output', str(output), '--quiet').returncode == 0


@pytest.mark.parametrize('args, message', [
    (['--no-gate'], '--no-gate cannot be used with --adc'),
    (['--sensor-filter-hz', '0,0'], '--sensor-filter-hz cannot be used with --adc'),
    (['--adc'], '--adc given more than once'),
])
def test_adc_bad_options(tmp_path, args, message):
    session = write(tmp_path / 'session.csv', adc_session_text(['0']))
    output = tmp_path / 'posture.csv'
    result = run('--adc', '--input', session, '--output', str(output), *args)
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith('armpose-sim: ' + message), result.stderr
    assert "Try 'armpose-sim --help'" in result.stderr
    assert not output.exists()
    assert leftovers(tmp_path, ['session.csv']) == []


@pytest.mark.parametrize('option, value', [('--mount', '1,0,0,0'), ('--shoulder', '0,0,0'),
                                           ('--accel-a-pos', '0,0,-0.1')])
def test_mounting_options_are_taken_in_adc_mode(armpose_sim, tmp_path, option, value):
    """The settings carry the shoulder, the mount and the points' positions (version 2):
    the option sets them as the other geometry options do."""
    session_path = tmp_path / 'session.csv'
    session_path.write_text('t\n0\n')
    result = subprocess.run([str(armpose_sim), '--adc', '--input', str(session_path),
                             '--output', str(tmp_path / 'out.csv'), option, value],
                            capture_output=True, text=True)
    assert "settings have no field" not in result.stderr
    assert 'cannot be used with --adc' not in result.stderr


def test_mounting_options_are_checked_in_adc_mode(armpose_sim, tmp_path):
    session_path = tmp_path / 'session.csv'
    session_path.write_text('t\n0\n')
    result = subprocess.run([str(armpose_sim), '--adc', '--input', str(session_path),
                             '--output', str(tmp_path / 'out.csv'), '--accel-b-pos',
                             '0,0,-0.5'], capture_output=True, text=True)
    assert result.returncode == 2 and '--accel-b-pos' in result.stderr, result.stderr


@pytest.mark.parametrize('args, clash', [
    (['--accel-a', '0.1', '--accel-a-pos', '0,0,-0.1'], '--accel-a and --accel-a-pos'),
    (['--accel-a-pos', '0,0,-0.1', '--accel-b', '0.2', '--accel-b-pos', '0,0,-0.2'],
     '--accel-b and --accel-b-pos')])
def test_a_point_given_twice_is_refused(armpose_sim, args, clash):
    result = subprocess.run([str(armpose_sim), '--input', 'x.csv', '--output', 'y.csv', *args],
                            capture_output=True, text=True)
    assert result.returncode == 2
    assert f'{clash} exclude each other' in result.stderr
