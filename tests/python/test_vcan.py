"""The SocketCAN test harness tests/vcan/run-in-vm.sh: frames sent with cansend and
canplayer on vcan0 arrive exactly as sent at candump; the script's exit status, output and
files come back; a timeout, a kernel panic, a hung boot and a missing module end with a
clear error and a non-zero status instead of a hang.

On this kind of machine (no CAN in the kernel) the frame test runs in the QEMU VM; on one
whose kernel has vcan it runs on the host (the harness decides). The failure-path tests
force the VM, and also run in host mode where that mode has the path. They fail, not skip,
when QEMU, the kernel image, busybox-static or can-utils are missing: `make test` installs
them (scripts/apt-packages.txt). Each VM run costs about 3.5 s here."""
import pathlib
import re
import subprocess
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
HARNESS = ROOT / 'tests/vcan/run-in-vm.sh'

# Sent with cansend: standard and extended (29-bit) identifiers, full data.
CANSEND_FRAMES = ['123#DEADBEEF', '1ABCDEF0#0011223344556677']
# Replayed with canplayer from a candump log: empty data, a remote frame, an extended
# identifier with leading zeros.
PLAYER_LOG = '(0.000000) vcan0 321#\n(0.010000) vcan0 321#R\n(0.020000) vcan0 00000042#CAFE\n'
PLAYER_FRAMES = ['321#', '321#R', '00000042#CAFE']
PROBE = '7FF#'

FRAMES_SCRIPT = f'''set -u
candump -L "$VCAN_IF" >dump.log &
dump=$!
# candump binds its socket some time after starting: send a probe frame until it logs one.
n=0
until grep -q ' {PROBE}$' dump.log; do
    n=$((n + 1)); [ "$n" -le 100 ] || {{ echo "candump never saw the probe" >&2; exit 3; }}
    cansend "$VCAN_IF" {PROBE}
    sleep 0.1
done
{chr(10).join(f'cansend "$VCAN_IF" {f}' for f in CANSEND_FRAMES)}
canplayer -I frames.log || exit 4
want={len(CANSEND_FRAMES) + len(PLAYER_FRAMES)}
n=0
until [ "$(grep -vc ' {PROBE}$' dump.log)" -ge "$want" ]; do
    n=$((n + 1)); [ "$n" -le 100 ] || {{ echo "frames missing" >&2; break; }}
    sleep 0.1
done
kill "$dump"
wait "$dump"
echo "frames sent"
'''

EXIT_C = r'''#include <stdio.h>
#include <stdlib.h>
int main(int argc, char **argv)
{
    printf("%s binary ran\n", argv[0]);
    return argc > 1 ? atoi(argv[1]) : 0;
}
'''


def run(tmp_path, script, *options, timeout=60):
    path = tmp_path / 'guest.sh'
    path.write_text(script)
    t0 = time.monotonic()
    proc = subprocess.run([str(HARNESS), *options, '--', str(path)], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)
    proc.elapsed = time.monotonic() - t0
    return proc


def test_frames_sent_on_vcan0_arrive_exactly(tmp_path):
    (tmp_path / 'frames.log').write_text(PLAYER_LOG)
    dump = tmp_path / 'out/dump.log'
    proc = run(tmp_path, FRAMES_SCRIPT, '--timeout', '60',
               '--put', f'{tmp_path / "frames.log"}', '--get', f'dump.log:{dump}')
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert 'frames sent' in proc.stdout
    entries = [re.fullmatch(r'\((\d+\.\d{6})\) (\S+) (\S+)', line)
               for line in dump.read_text().splitlines()]
    assert all(entries), dump.read_text()
    assert {m.group(2) for m in entries} == {'vcan0'}
    times = [float(m.group(1)) for m in entries]
    assert times == sorted(times)
    frames = [m.group(3) for m in entries]
    probes = next(i for i, f in enumerate(frames) if f != PROBE)
    assert probes >= 1
    assert frames[probes:] == CANSEND_FRAMES + PLAYER_FRAMES


@pytest.mark.parametrize('mode', ['--vm', '--no-vm'])
def test_exit_status_output_and_files_come_back(tmp_path, mode):
    for kind, flags in (('static', ['-static']), ('dynamic', [])):
        subprocess.run(['cc', '-O1', *flags, '-x', 'c', '-', '-o', str(tmp_path / kind)],
                       input=EXIT_C, text=True, check=True)
    data = tmp_path / 'data'
    data.mkdir()
    (data / 'input.txt').write_text('payload\n')
    script = '''./static
cp data/input.txt copy.txt
mkdir -p outdir && echo nested >outdir/file.txt
echo "to stderr" >&2
./dynamic 7
'''
    proc = run(tmp_path, script, mode, '--no-iface', '--timeout', '60',
               '--put', str(tmp_path / 'static'), '--put', f'{tmp_path / "dynamic"}:dynamic',
               '--put', str(data),
               '--get', f'copy.txt:{tmp_path / "back/copy.txt"}',
               '--get', f'outdir:{tmp_path / "back/outdir"}',
               '--get', f'never-written.txt:{tmp_path / "back/never.txt"}')
    assert proc.returncode == 7, proc.stdout + proc.stderr
    assert proc.stdout.splitlines() == ['./static binary ran', './dynamic binary ran']
    assert 'to stderr' in proc.stderr
    assert (tmp_path / 'back/copy.txt').read_text() == 'payload\n'
    assert (tmp_path / 'back/outdir/file.txt').read_text() == 'nested\n'
    assert not (tmp_path / 'back/never.txt').exists()


def test_success_without_a_requested_file_is_an_error(tmp_path):
    proc = run(tmp_path, 'true\n', '--no-vm', '--no-iface',
               '--get', f'absent.txt:{tmp_path / "absent.txt"}')
    assert proc.returncode == 125
    assert 'did not create absent.txt' in proc.stderr


@pytest.mark.parametrize('mode, timeout', [('--vm', 10), ('--no-vm', 1)])
def test_a_script_running_out_of_time_is_killed(tmp_path, mode, timeout):
    proc = run(tmp_path, 'echo started\necho late >late.txt\nsleep 600\n', mode, '--no-iface',
               '--timeout', str(timeout), '--get', f'late.txt:{tmp_path / "late.txt"}')
    assert proc.returncode == 124, proc.stdout + proc.stderr
    assert 'timeout' in proc.stderr
    assert proc.stdout == 'started\n'
    assert (tmp_path / 'late.txt').read_text() == 'late\n'
    assert proc.elapsed < timeout + 3


def test_a_hung_boot_is_killed(tmp_path):
    # PID 1 is `sleep 600` instead of the harness's /init: nothing ever answers.
    proc = run(tmp_path, 'true\n', '--vm', '--timeout', '1', '--append', 'rdinit=/bin/sleep -- 600')
    assert proc.returncode == 124, proc.stderr
    assert 'did not finish within 1 s' in proc.stderr
    assert 'had not reached /init' in proc.stderr
    assert proc.elapsed < 10


def test_a_kernel_panic_is_reported(tmp_path):
    proc = run(tmp_path, 'true\n', '--vm', '--timeout', '30', '--append', 'rdinit=/nonexistent')
    assert proc.returncode == 125, proc.stderr
    assert 'kernel panic' in proc.stderr
    assert proc.elapsed < 25


def test_a_missing_module_is_reported(tmp_path):
    proc = run(tmp_path, 'true\n', '--vm', '--module', 'no-such-module')
    assert proc.returncode == 125
    assert 'kernel module no_such_module' in proc.stderr
