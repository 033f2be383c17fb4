"""armpose-sim and the files it is given: outputs that are devices or pipes (written, never
replaced), an output that is one of the inputs (refused), NUL bytes in any text input, a
FIFO that delivers its rows in pieces, untrusted text (interface names, file names, option
values) on standard error and in --can-out, and write errors on every stream.
Runs the sanitized build (env ARMPOSE_SIM overrides the path)."""
import os
import pathlib
import stat
import subprocess
import tempfile
import time

import pytest

from armpose import candump, session as session_io, simulate

REPO = os.path.normpath(os.path.join(os.path.dirname(__file__), '..', '..'))
SIM = os.path.abspath(os.environ.get('ARMPOSE_SIM')
                      or os.path.join(REPO, 'build', 'host-san', 'armpose-sim'))
DATA = os.path.join(REPO, 'tests', 'data', 'reliability')

REQUIRED = ['t', 'gyro_x', 'gyro_y', 'gyro_z', 'acc_a_x', 'acc_a_y', 'acc_a_z',
            'acc_b_x', 'acc_b_y', 'acc_b_z', 'wrist_x', 'wrist_y', 'wrist_z',
            'hand_q0', 'hand_q1', 'hand_q2', 'hand_q3']
REST = {'gyro_x': '0', 'gyro_y': '0', 'gyro_z': '0',
        'acc_a_x': '0', 'acc_a_y': '0', 'acc_a_z': '9.81',
        'acc_b_x': '0', 'acc_b_y': '0', 'acc_b_z': '9.81',
        'wrist_x': '0.27', 'wrist_y': '0', 'wrist_z': '-0.3',
        'hand_q0': '1', 'hand_q1': '0', 'hand_q2': '0', 'hand_q3': '0'}
# Linux's memory devices: the same driver as /dev/null and /dev/full, in a node of the
# test's own, so that a regression replaces that node and not the machine's /dev/null.
MEM_MAJOR, NULL_MINOR, FULL_MINOR = 1, 3, 7
ENOSPC_TEXT = 'No space left on device'


@pytest.fixture(scope='module', autouse=True)
def binary():
    if not os.access(SIM, os.X_OK):
        pytest.fail(f'{SIM} not built: run `make {os.path.relpath(SIM, REPO)}` '
                    '(or set ARMPOSE_SIM)')


def run(*args, timeout=60, **kwargs):
    """The simulator; standard output and error captured unless given."""
    kwargs.setdefault('stdout', subprocess.PIPE)
    kwargs.setdefault('stderr', subprocess.PIPE)
    return subprocess.run([SIM, *map(str, args)], text=True, timeout=timeout, **kwargs)


def session_text(times, columns=REQUIRED):
    lines = ['# armpose test session', ','.join(columns)]
    lines += [','.join(dict(REST, t=t)[c] for c in columns) for t in times]
    return '\n'.join(lines) + '\n'


def write(path, text):
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return path


@pytest.fixture(scope='module')
def board(tmp_path_factory):
    """A 50 ms ADC session and its robot's log (2 frames a row), for the board modes."""
    directory = tmp_path_factory.mktemp('board')
    columns = simulate.simulate('fast', 0.05, 4)
    session = directory / 'session.csv'
    session_io.write_session(session, columns, columns.comments)
    robot = directory / 'robot.log'
    candump.write_log(robot, candump.robot_frames(session))
    return {'session': session, 'robot': robot, 'rows': len(columns['t'])}


def device_node(path, minor):
    """A character device node of the memory driver at path, or a skip saying why not."""
    if os.geteuid() != 0:
        pytest.skip('creating a device node needs root (the test makes its own /dev/null '
                    'and /dev/full instead of risking the real ones)')
    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(MEM_MAJOR, minor))
        with open(path, 'wb'):
            pass
    except PermissionError as error:
        pytest.skip(f'cannot create or open a device node here: {error}')
    return path


def assert_still_device(path, minor):
    info = os.lstat(path)
    assert stat.S_ISCHR(info.st_mode), f'{path} was replaced by a regular file'
    assert info.st_rdev == os.makedev(MEM_MAJOR, minor)


# --- Outputs that are not regular files: written directly --------------------------------

def test_output_to_a_null_device_leaves_the_device(tmp_path):
    node = device_node(tmp_path / 'null', NULL_MINOR)
    session = write(tmp_path / 's.csv', session_text(['0', '0.001']))
    result = run('--input', session, '--output', node, '--quiet')
    assert result.returncode == 0, result.stderr
    assert_still_device(node, NULL_MINOR)
    assert sorted(os.listdir(tmp_path)) == ['null', 's.csv']


def test_output_to_a_full_device_is_a_write_error(tmp_path):
    node = device_node(tmp_path / 'full', FULL_MINOR)
    session = write(tmp_path / 's.csv', session_text(['0', '0.001']))
    result = run('--input', session, '--output', node, '--quiet')
    assert result.returncode == 1
    assert result.stderr == f'armpose-sim: {node}: write error: {ENOSPC_TEXT}\n'
    assert_still_device(node, FULL_MINOR)
    assert sorted(os.listdir(tmp_path)) == ['full', 's.csv']


def test_can_out_to_devices(board, tmp_path):
    null = device_node(tmp_path / 'null', NULL_MINOR)
    full = device_node(tmp_path / 'full', FULL_MINOR)
    result = run('--adc-replay', board['session'], '--can-in', board['robot'],
                 '--can-out', null, '--quiet')
    assert result.returncode == 0, result.stderr
    assert_still_device(null, NULL_MINOR)
    result = run('--adc-replay', board['session'], '--can-in', board['robot'],
                 '--can-out', full, '--quiet')
    assert result.returncode == 1
    assert result.stderr == f'armpose-sim: {full}: write error: {ENOSPC_TEXT}\n'
    assert_still_device(full, FULL_MINOR)
    assert sorted(os.listdir(tmp_path)) == ['full', 'null']


def drain_fifo(fd):
    chunks = []
    while True:
        try:
            chunk = os.read(fd, 65536)
        except BlockingIOError:
            break
        if not chunk:
            break
        chunks.append(chunk)
    return b''.join(chunks)


@pytest.mark.parametrize('mode', ['posture', 'can'])
def test_output_to_a_fifo_is_written_through_it(board, tmp_path, mode):
    """A FIFO stays a FIFO, and what its reader gets is the output. The read end is held
    open without blocking, and the outputs fit a pipe's buffer, so no thread has to wait
    on the FIFO: a regression that replaces it leaves the reader with nothing."""
    fifo = tmp_path / 'out.fifo'
    os.mkfifo(fifo)
    read_end = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
    try:
        if mode == 'posture':
            session = write(tmp_path / 's.csv', session_text(['0', '0.001', '0.002']))
            result = run('--input', session, '--output', fifo, '--quiet')
            expected = run('--input', session, '--output', '-', '--quiet').stdout
        else:
            result = run('--adc-replay', board['session'], '--can-in', board['robot'],
                         '--can-out', fifo, '--quiet')
            expected = run('--adc-replay', board['session'], '--can-in', board['robot'],
                           '--can-out', '-', '--quiet').stdout
        got = drain_fifo(read_end)
    finally:
        os.close(read_end)
    assert result.returncode == 0, result.stderr
    assert 0 < len(expected) < 65536
    assert got == expected.encode()
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert not [n for n in os.listdir(tmp_path) if '.tmp.' in n]


def test_output_through_a_symbolic_link(tmp_path):
    """A link to a regular file: the file is replaced (on success only) and the link kept."""
    session = write(tmp_path / 's.csv', session_text(['0', '0.001']))
    real = write(tmp_path / 'real.csv', 'old\n')
    os.symlink('real.csv', tmp_path / 'link.csv')
    result = run('--input', session, '--output', tmp_path / 'link.csv', '--quiet')
    assert result.returncode == 0, result.stderr
    assert os.path.islink(tmp_path / 'link.csv')
    assert real.read_text() == run('--input', session, '--output', '-', '--quiet').stdout
    bad = write(tmp_path / 'bad.csv', session_text(['0', 'x']))
    assert run('--input', bad, '--output', tmp_path / 'link.csv').returncode == 1
    assert os.path.islink(tmp_path / 'link.csv')
    assert real.read_text().startswith('t,qs0')
    assert sorted(os.listdir(tmp_path)) == ['bad.csv', 'link.csv', 'real.csv', 's.csv']


def test_output_to_dev_stdout_redirected_to_a_file(tmp_path):
    """/dev/stdout is a link to /proc/self/fd/1, in /dev: a temporary file and a rename
    there would put a regular file in /dev in place of the link. The test's own link to
    /proc/self/fd/1 stands in for it."""
    if not os.path.exists('/proc/self/fd/1'):
        pytest.skip('no /proc/self/fd (not Linux)')
    session = write(tmp_path / 's.csv', session_text(['0', '0.001']))
    os.symlink('/proc/self/fd/1', tmp_path / 'stdout')
    captured = tmp_path / 'captured.csv'
    with open(captured, 'wb') as stdout:
        result = run('--input', session, '--output', tmp_path / 'stdout', '--quiet',
                     stdout=stdout)
    assert result.returncode == 0, result.stderr
    assert os.readlink(tmp_path / 'stdout') == '/proc/self/fd/1'
    assert captured.read_text() == run('--input', session, '--output', '-', '--quiet').stdout
    assert sorted(os.listdir(tmp_path)) == ['captured.csv', 's.csv', 'stdout']


def test_output_that_is_a_directory(tmp_path):
    session = write(tmp_path / 's.csv', session_text(['0']))
    (tmp_path / 'out').mkdir()
    result = run('--input', session, '--output', tmp_path / 'out')
    assert result.returncode == 1
    assert result.stderr == f'armpose-sim: {tmp_path / "out"}: Is a directory\n'
    assert sorted(os.listdir(tmp_path)) == ['out', 's.csv']


# --- An output that is one of the inputs: refused, the input untouched ---------------------

def refused(result, message):
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith(f'armpose-sim: {message}'), result.stderr
    assert "Try 'armpose-sim --help'" in result.stderr


def test_output_that_is_the_input_is_refused(tmp_path):
    text = session_text(['0', '0.001'])
    session = write(tmp_path / 's.csv', text)
    os.link(session, tmp_path / 'hard.csv')
    for output in (session, f'{tmp_path}/./s.csv', tmp_path / 'hard.csv'):
        result = run('--input', session, '--output', output)
        refused(result, f'--output {output} is the same file as --input {session}')
        assert session.read_text() == text
    result = run('--adc', '--input', session, '--output', tmp_path / 'hard.csv')
    refused(result, f'--output {tmp_path / "hard.csv"} is the same file as --input')
    assert sorted(os.listdir(tmp_path)) == ['hard.csv', 's.csv']


def test_standard_streams_that_are_the_other_file_are_refused(tmp_path):
    text = session_text(['0', '0.001'])
    session = write(tmp_path / 's.csv', text)
    with open(session, 'rb') as stdin:
        result = run('--input', '-', '--output', session, stdin=stdin)
    refused(result, f'--output {session} is the same file as --input -')
    with open(session, 'ab') as stdout:
        result = run('--input', session, '--output', '-', stdout=stdout)
    refused(result, f'--output - is the same file as --input {session}')
    assert session.read_text() == text


def test_can_out_that_is_an_input_is_refused(board, tmp_path):
    robot = tmp_path / 'r.log'
    robot.write_bytes(board['robot'].read_bytes())
    lines = len(robot.read_text().splitlines())
    session = tmp_path / 'session.csv'
    session.write_bytes(board['session'].read_bytes())
    result = run('--adc-replay', session, '--can-in', 'r.log', '--can-out', './r.log',
                 cwd=tmp_path)
    refused(result, '--can-out ./r.log is the same file as --can-in r.log')
    assert len(robot.read_text().splitlines()) == lines
    result = run('--adc-replay', session, '--can-in', robot, '--can-out', session)
    refused(result, f'--can-out {session} is the same file as --adc-replay {session}')
    assert session.read_bytes() == board['session'].read_bytes()
    storage = tmp_path / 'flash'
    result = run('--adc-replay', session, '--can-in', robot, '--storage', storage,
                 '--can-out', storage / 'slot1.bin')
    refused(result, f'--can-out {storage / "slot1.bin"} is the same file as '
            f'--storage {storage} (its slot1.bin)')
    assert os.path.getsize(storage / 'slot1.bin') == 16384
    assert sorted(os.listdir(tmp_path)) == ['flash', 'r.log', 'session.csv']


# --- NUL bytes: an error with the line, in every text input --------------------------------

def nul_error(result, name, line, byte):
    assert result.returncode == 1, result.stderr
    assert result.stderr == (f'armpose-sim: {name}:{line}: NUL byte (byte {byte} of the line): '
                             'not a text file\n')


@pytest.mark.parametrize('line, byte', [(1, 1), (2, 5), (4, 3), (5, 30)])
def test_nul_in_a_session_names_its_line(tmp_path, line, byte):
    lines = session_text(['0', '0.001', '0.002']).encode().split(b'\n')
    target = bytearray(lines[line - 1])
    target[byte - 1:byte] = b'\0'                    # a byte replaced, the length kept
    lines[line - 1] = bytes(target)
    session = write(tmp_path / 's.csv', b'\n'.join(lines))
    output = tmp_path / 'p.csv'
    nul_error(run('--input', session, '--output', output), session, line, byte)
    assert sorted(os.listdir(tmp_path)) == ['s.csv']


def test_nul_in_the_ignored_tail_of_a_row(tmp_path):
    """After the last column read, a row is only counted, not parsed: the NUL is found
    all the same."""
    text = session_text(['0', '0.001'], REQUIRED + ['hand_q3']).replace(
        ',hand_q3\n', ',note\n')
    lines = text.encode().split(b'\n')
    lines[3] = lines[3][:-1] + b'\0'
    session = write(tmp_path / 's.csv', b'\n'.join(lines))
    nul_error(run('--input', session, '--output', tmp_path / 'p.csv'), session, 4,
              len(lines[3]))


def test_dev_zero_ends_at_once_with_the_nul_error(board, tmp_path):
    zero = '/dev/zero'
    if not os.path.exists(zero):
        pytest.skip('no /dev/zero')
    started = time.monotonic()
    nul_error(run('--input', zero, '--output', tmp_path / 'p.csv', timeout=20), zero, 1, 1)
    nul_error(run('--adc', '--input', zero, '--output', tmp_path / 'p.csv', timeout=20),
              zero, 1, 1)
    nul_error(run('--adc-replay', zero, '--can-in', board['robot'], '--can-out',
                  tmp_path / 'o.log', timeout=20), zero, 1, 1)
    nul_error(run('--adc-replay', board['session'], '--can-in', zero, '--can-out',
                  tmp_path / 'o.log', timeout=20), zero, 1, 1)
    assert time.monotonic() - started < 20
    assert os.listdir(tmp_path) == []


def test_a_two_gigabyte_log_of_nul_bytes(board, tmp_path):
    zeros = tmp_path / 'zeros.log'
    with open(zeros, 'wb') as f:
        f.truncate(2 << 30)                          # sparse: no disk, all NUL bytes
    result = run('--adc-replay', board['session'], '--can-in', zeros, '--can-out',
                 tmp_path / 'o.log', timeout=120)
    nul_error(result, zeros, 1, 1)
    assert os.listdir(tmp_path) == ['zeros.log']


def test_a_frame_hidden_behind_a_nul_in_a_comment_is_not_received(board, tmp_path):
    """nul-smuggle.log: line 3 is '#', NUL, 500 x and a frame; cut at the NUL, the line
    was a comment and its frame a line of its own, received."""
    log = os.path.join(DATA, 'nul-smuggle.log')
    result = run('--adc-replay', board['session'], '--can-in', log, '--can-out',
                 tmp_path / 'o.log')
    nul_error(result, log, 3, 2)
    assert os.listdir(tmp_path) == []


def test_nul_in_a_log_line_names_its_line(board, tmp_path):
    lines = board['robot'].read_bytes().split(b'\n')
    lines[6] = lines[6][:20] + b'\0' + lines[6][21:]
    log = write(tmp_path / 'r.log', b'\n'.join(lines))
    nul_error(run('--adc-replay', board['session'], '--can-in', log, '--can-out',
                  tmp_path / 'o.log'), log, 7, 21)
    assert os.listdir(tmp_path) == ['r.log']


# --- A FIFO that delivers its rows in pieces -----------------------------------------------

def feed_in_pieces(fifo, pieces, pause_s):
    """One writer: the pieces as separate writes, a pause between them."""
    fd = os.open(fifo, os.O_WRONLY)
    try:
        for k, piece in enumerate(pieces):
            if k > 0:
                time.sleep(pause_s)
            os.write(fd, piece.encode())
    finally:
        os.close(fd)


def feed_session(source, text, pieces_at, pause_s=0.5, writers=1, args=('--output', '-')):
    """armpose-sim reading text from a FIFO or its standard input (a pipe), written in
    pieces cut at pieces_at with a pause between them: by one writer, or (writers=2) by two
    in turn, the first closing before the second opens, which to the reader is an end."""
    cuts = [0, *pieces_at, len(text)]
    pieces = [text[a:b] for a, b in zip(cuts, cuts[1:])]
    if source == 'fifo':
        path = pathlib.Path(tempfile.mkdtemp()) / 'session.fifo'
        os.mkfifo(path)
        process = subprocess.Popen([SIM, '--input', str(path), *args, '--quiet'],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        if writers == 1:
            feed_in_pieces(path, pieces, pause_s)
        else:
            feed_in_pieces(path, pieces[:1], 0)
            time.sleep(pause_s)
            try:
                fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)
                os.write(fd, ''.join(pieces[1:]).encode())
                os.close(fd)
            except OSError:
                pass    # the reader saw the end and left: nobody reads the rest
    else:
        read_end, write_end = os.pipe()
        process = subprocess.Popen([SIM, '--input', '-', *args, '--quiet'], stdin=read_end,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        os.close(read_end)
        for k, piece in enumerate(pieces):
            if k > 0:
                time.sleep(pause_s)
            os.write(write_end, piece.encode())
        os.close(write_end)
    return process.communicate(timeout=60) + (process.returncode,)


@pytest.mark.parametrize('source', ['fifo', 'stdin'])
def test_a_stream_fed_in_two_writes_with_a_pause(source):
    """The reader sees the first write as a short read, then waits: the last field is
    whole. t is the last column, so the posture's first field shows what was read."""
    columns = REQUIRED[1:] + ['t']
    text = session_text(['0', '0.0170900925'], columns)
    cut = text.rindex('0.0170') + len('0.0170')
    out, err, returncode = feed_session(source, text, [cut])
    assert returncode == 0, err
    assert [line.split(',')[0] for line in out.splitlines()[1:]] == ['0.000000', '0.017090']


@pytest.mark.parametrize('source', ['fifo', 'stdin'])
def test_a_stream_that_ends_inside_a_line_is_cut_short(source):
    """From a stream a last line without its newline may be half a value (0.0170 of
    0.0170900925): the truncated-input error, and the cut row is not output."""
    columns = REQUIRED[1:] + ['t']
    text = session_text(['0', '0.0170900925'], columns).rstrip('\n')
    out, err, returncode = feed_session(source, text, [text.rindex('0.0170') + 6])
    assert returncode == 1
    assert ':4: the input ended inside this line (cut short?)' in err
    assert '0.0170' not in out


def test_a_fifo_whose_first_writer_stops_mid_field_is_cut_short():
    columns = REQUIRED[1:] + ['t']
    text = session_text(['0', '0.0170900925'], columns)
    out, err, returncode = feed_session('fifo', text, [text.rindex('0.0170') + 6], writers=2)
    assert returncode == 1
    assert 'cut short?' in err
    assert '0.017000' not in out


def test_a_regular_file_may_end_without_a_newline(tmp_path):
    columns = REQUIRED[1:] + ['t']
    path = tmp_path / 'session.csv'
    path.write_text(session_text(['0', '0.0170900925'], columns).rstrip('\n'))
    result = run('--input', path, '--output', '-', '--quiet')
    assert result.returncode == 0, result.stderr
    assert [line.split(',')[0] for line in result.stdout.splitlines()[1:]] == \
        ['0.000000', '0.017090']


def test_a_fifo_fed_in_pieces_to_the_board(board, tmp_path):
    text = board['session'].read_text()
    fifo = tmp_path / 'session.fifo'
    os.mkfifo(fifo)
    process = subprocess.Popen([SIM, '--adc-replay', str(fifo), '--can-in', str(board['robot']),
                                '--can-out', '-', '--quiet'],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    middle = len(text) // 2
    feed_in_pieces(fifo, [text[:middle], text[middle:]], 0.3)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 0, err
    expected = run('--adc-replay', board['session'], '--can-in', board['robot'],
                   '--can-out', '-', '--quiet')
    assert out == expected.stdout


# --- Untrusted text, escaped --------------------------------------------------------------

def test_interface_names_are_escaped(board, tmp_path):
    """esc-iface.log names its interface 'v', ESC, '[31mRED': a terminal would turn the
    rest red. Its error frame (bus-off) is reported with the name."""
    out = tmp_path / 'o.log'
    result = run('--adc-replay', board['session'], '--can-in',
                 os.path.join(DATA, 'esc-iface.log'), '--can-out', out)
    assert result.returncode == 0, result.stderr
    assert '\x1b' not in result.stderr
    assert 'armpose-sim: CAN v\\x1b[31mRED: bus-off (t=' in result.stderr
    text = out.read_bytes()
    assert b'\x1b' not in text
    assert {line.split(b' ')[1] for line in text.splitlines()} == {b'v\\x1b[31mRED'}
    assert all(0x20 <= byte < 0x7f for byte in text.replace(b'\n', b''))


@pytest.mark.parametrize('args, shown', [
    (['--input', 'a\x1b[2Jb.csv', '--output', 'p.csv'],
     "armpose-sim: a\\x1b[2Jb.csv: No such file or directory\n"),
    (['--input', 's.csv', '--output', 'p.csv', '--upper-arm', '\x1b[31m'],
     "armpose-sim: --upper-arm: not a finite number: '\\x1b[31m'\n"),
    (['--\x07bell'], "armpose-sim: unknown option '--\\x07bell'\n"),
    (['\x1b]0;title\x07'], "armpose-sim: unexpected argument '\\x1b]0;title\\x07' "),
    (['--adc-replay', 's.csv', '--can', '\x1b' * 20],
     "armpose-sim: --can: an interface name has 1 to 15 characters, got '" + '\\x1b' * 15),
])
def test_command_line_text_is_escaped(tmp_path, args, shown):
    write(tmp_path / 's.csv', session_text(['0']))
    result = run(*args, cwd=tmp_path)
    assert result.returncode != 0
    assert '\x1b' not in result.stderr and '\x07' not in result.stderr
    assert result.stderr.startswith(shown), result.stderr


def test_a_long_option_is_cut(tmp_path):
    name = '--' + 'x' * 100_000
    result = run(name)
    assert result.returncode == 2
    first = result.stderr.splitlines()[0]
    assert first.startswith("armpose-sim: unknown option '--xxxx")
    assert first.endswith("...'")
    assert len(result.stderr) < 200
    result = run('--input', 's.csv', '--output', 'p.csv', '--forearm', '9' * 100_000,
                 cwd=tmp_path)
    assert result.returncode == 2
    assert len(result.stderr) < 200


# --- Write errors, on every stream --------------------------------------------------------

def full(mode='wb'):
    if not os.path.exists('/dev/full'):
        pytest.skip('no /dev/full')
    return open('/dev/full', mode)


def test_help_to_a_full_standard_output():
    with full() as stdout:
        result = run('--help', stdout=stdout)
    assert result.returncode == 1
    assert result.stderr == f'armpose-sim: <stdout>: write error: {ENOSPC_TEXT}\n'


def test_summary_to_a_full_standard_error(board, tmp_path):
    session = write(tmp_path / 's.csv', session_text(['0', '0.001']))
    with full() as stderr:
        result = run('--input', session, '--output', tmp_path / 'p.csv', stderr=stderr)
    assert result.returncode == 1
    with full() as stderr:
        result = run('--input', session, '--output', tmp_path / 'q.csv', '--quiet',
                     stderr=stderr)
    assert result.returncode == 0                    # nothing to say, nothing lost
    with full() as stderr:
        result = run('--adc-replay', board['session'], '--can-in', board['robot'],
                     '--can-out', tmp_path / 'o.log', stderr=stderr)
    assert result.returncode == 1
    with full() as stderr:
        result = run('--bogus', stderr=stderr)
    assert result.returncode == 2                    # the usage error's own status


def test_can_out_to_a_full_standard_output(board):
    with full() as stdout:
        result = run('--adc-replay', board['session'], '--can-in', board['robot'],
                     '--can-out', '-', '--quiet', stdout=stdout)
    assert result.returncode == 1
    assert result.stderr == f'armpose-sim: <stdout>: write error: {ENOSPC_TEXT}\n'
