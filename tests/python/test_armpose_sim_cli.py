"""armpose-sim command line: options, exit codes, error messages, and that a failed run
leaves no output behind. Runs the sanitized build (env ARMPOSE_SIM overrides the path)."""
import os
import signal
import subprocess
import time

import pytest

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
                   '--quiet', '--help'):
        assert option in result.stdout
    for default in ('0.3 m', '0.27 m', '0.1 m', '0.22 m', '50,40 Hz'):
        assert default in result.stdout
    assert 'Exit status' in result.stdout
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

def data_error(tmp_path, text, expected_message):
    session = write(tmp_path / 'session.csv', text)
    output = tmp_path / 'posture.csv'
    result = run('--input', session, '--output', str(output))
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
    (['--quiet=1'], '--quiet takes no value'),
    (['--quiet', '--quiet'], '--quiet given more than once'),
    (['stray'], "unexpected argument 'stray'"),
    (['--accel-a', '0.5'], 'invalid configuration: invalid geometry'),
    (['--accel-a', '0.1', '--accel-b', '0.1'], 'invalid configuration: invalid geometry'),
    (['--upper-arm', '-0.3'], 'invalid configuration: invalid geometry'),
    (['--handle-offset', '2,0,0,0'], 'invalid configuration: invalid geometry'),
    (['--sensor-filter-hz', '-1,40'], 'invalid configuration'),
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
