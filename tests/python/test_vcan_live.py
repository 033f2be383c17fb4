"""armpose-sim's live mode (--adc-replay with --can IFACE) on a real SocketCAN bus: vcan0 in
the QEMU VM of tests/vcan/run-in-vm.sh (this machine's kernel has no CAN), against the log
mode on this machine.

One VM boot runs every live case, in order: a missing interface; the robot's log replayed
by canplayer at its recorded rate while candump records the bus; the same with a robot that
stops halfway; error frames, then SIGTERM, for a board waiting for its robot. The static
build (build/host-static/armpose-sim, the release objects) runs in the VM, and the same
binary runs the log mode here, so the two recordings are compared byte for byte: the
board's frames must be identical, in the same order and number. Only their timestamps may
differ (the bus's real time against the log mode's virtual time). The pacing makes that
hold: each frame is released by the pose of its row, the silence rule only after the robot
stopped, and the summary's on_timeout says which.

About 20 s here: boot 3.5 s, two 3 s replays (canplayer keeps the recorded rate), the
rest is the VM's TCG speed (armpose-sim ~30x slower than on this machine, still far above
1 kHz)."""
import math
import os
import pathlib
import re
import socket
import subprocess
import time

import numpy as np
import pytest

from armpose import candump, session as session_io, simulate

ROOT = pathlib.Path(__file__).resolve().parents[2]
HARNESS = ROOT / 'tests/vcan/run-in-vm.sh'
STATIC_SIM = pathlib.Path(os.environ.get('ARMPOSE_SIM_STATIC',
                                         ROOT / 'build/host-static/armpose-sim'))
DURATION_S = 3.0
ROWS = 3001
STOP_ROW = 1500               # the second robot log ends with this row's pose
MARKER = '7FE#'               # between the two recordings in the candump log
PROBE = '7FF#'
# A generous but meaningful bound on the estimator's accuracy (about 0.1 deg per joint on
# this scenario, docs/benchmarks.md), after it settled.
TRUTH_RMS_BOUND_DEG = 0.5
SETTLE_S = 1.0

GUEST_SCRIPT = f'''set -u
wait_ready() {{  # stderr file, pid
    n=0
    until grep -q 'armpose-sim: ready on' "$1"; do
        n=$((n + 1))
        if [ "$n" -gt 400 ] || ! kill -0 "$2" 2>/dev/null; then
            echo "no ready line in $1" >&2; cat "$1" >&2; return 1
        fi
        sleep 0.05
    done
}}
live() {{  # name, robot log, options...
    name=$1 robot=$2; shift 2
    ./armpose-sim --adc-replay session.csv --can "$VCAN_IF" "$@" 2>"$name.err" &
    sim=$!
    wait_ready "$name.err" "$sim" || exit 4
    canplayer -I "$robot" "$VCAN_IF=vcan0" || exit 5
    wait "$sim"
    echo $? >"$name.rc"
}}

./armpose-sim --adc-replay session.csv --can vcan9 2>missing.err
echo $? >missing.rc

# A large receive buffer: candump must not drop what it records when the VM stalls.
candump -r 8000000 -L "$VCAN_IF" >bus.log &
dump=$!
n=0
until grep -q ' {PROBE}$' bus.log; do
    n=$((n + 1)); [ "$n" -le 100 ] || {{ echo "candump never saw the probe" >&2; exit 3; }}
    cansend "$VCAN_IF" {PROBE}
    sleep 0.1
done
live clean robot.log --pace-timeout 500
cansend "$VCAN_IF" {MARKER}
live stop robot-stop.log --pace-timeout 500
sleep 0.3
kill "$dump"
wait "$dump"

./armpose-sim --adc-replay session.csv --can "$VCAN_IF" 2>term.err &
sim=$!
wait_ready term.err "$sim" || exit 4
cansend "$VCAN_IF" 20000004#0020000000000000    # error frame: controller, TX error-passive
cansend "$VCAN_IF" 20000040#0000000000000000    # error frame: bus-off
cansend "$VCAN_IF" 123#00                       # not for the board: filtered out
sleep 0.5
kill -TERM "$sim"
wait "$sim"
echo $? >term.rc
'''
OUTPUTS = ['bus.log', 'missing.err', 'missing.rc', 'clean.err', 'clean.rc', 'stop.err',
           'stop.rc', 'term.err', 'term.rc']


def summary(stderr):
    found = {}
    for line in stderr.splitlines():
        match = re.match(r'armpose-sim: (\w+): (.*)', line)
        if match:
            found[match.group(1)] = dict(re.findall(r'(\w+)=([\w,.-]+)', match.group(2)))
    return found


def board_frames(frames):
    return [(f.can_id, f.data) for f in frames
            if f.kind == 'data' and f.can_id in candump.BOARD_IDS]


@pytest.fixture(scope='module')
def static_sim():
    if not STATIC_SIM.exists():
        subprocess.run(['make', '--no-print-directory', '-C', str(ROOT),
                        str(STATIC_SIM.relative_to(ROOT))], check=True, capture_output=True)
    return STATIC_SIM


@pytest.fixture(scope='module')
def vm(tmp_path_factory, static_sim):
    """The session, both robot logs, the VM's results and the log mode's output of each."""
    work = tmp_path_factory.mktemp('vcan_live')
    columns = simulate.simulate('fast', DURATION_S, 5)
    session = work / 'session.csv'
    session_io.write_session(session, columns, columns.comments)
    frames = candump.robot_frames(session)
    candump.write_log(work / 'robot.log', frames)
    candump.write_log(work / 'robot-stop.log', frames[:2 * (STOP_ROW + 1)])
    script = work / 'guest.sh'
    script.write_text(GUEST_SCRIPT)
    back = work / 'back'
    options = ['--timeout', '100', '--put', str(static_sim), '--put', str(session),
               '--put', str(work / 'robot.log'), '--put', str(work / 'robot-stop.log')]
    for name in OUTPUTS:
        options += ['--get', f'{name}:{back / name}']
    started = time.monotonic()
    proc = subprocess.run([str(HARNESS), *options, '--', str(script)], capture_output=True,
                          text=True, timeout=115, cwd=ROOT)
    elapsed = time.monotonic() - started
    assert proc.returncode == 0, proc.stdout + proc.stderr
    results = {name: (back / name).read_text() for name in OUTPUTS if name != 'bus.log'}

    recorded = candump.read_log(back / 'bus.log')
    split = next(i for i, f in enumerate(recorded) if f.line().endswith(' ' + MARKER))
    logged = {}
    for name, robot in (('clean', 'robot.log'), ('stop', 'robot-stop.log')):
        out = work / f'{name}.out.log'
        result = subprocess.run([str(static_sim), '--adc-replay', str(session), '--can-in',
                                 str(work / robot), '--can-out', str(out)],
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 0, result.stderr
        logged[name] = (candump.read_log(out), result.stderr)
    return {'columns': columns, 'results': results, 'elapsed': elapsed,
            'live': {'clean': recorded[:split], 'stop': recorded[split + 1:]},
            'logged': logged, 'harness': proc.stderr}


def test_the_vm_run_fits_the_budget(vm):
    assert vm['elapsed'] < 60, vm['harness']


def test_live_clean_run_matches_the_log_mode_frame_for_frame(vm):
    assert vm['results']['clean.rc'].strip() == '0', vm['results']['clean.err']
    live = board_frames(vm['live']['clean'])
    logged = board_frames(vm['logged']['clean'][0])
    assert len(live) == len(logged) == 5 * 301 + 3 * 31, vm['results']['clean.err']
    assert live == logged, vm['results']['clean.err']
    s = summary(vm['results']['clean.err'])
    # Every frame released by its own row's pose: the reason the outputs can be identical.
    assert s['board']['pacing'] == 'live'
    assert s['board']['on_pose'] == str(ROWS) and s['board']['on_timeout'] == '0'
    assert s['app']['poses_received'] == s['app']['frames'] == str(ROWS)
    assert s['loop']['tx_dropped'] == '0' and s['loop']['tx_unsent'] == '0'
    for key in ('filtered', 'error_frames', 'tx_errors', 'rx_overruns', 'unknown_id',
                'bad_dlc', 'bad_crc', 'counter_repeated', 'counter_jump', 'out_of_range',
                'orphan_half'):
        assert s['can'][key] == '0', key
    assert s['can']['received'] == str(2 * ROWS)
    # The summary's figures are the log mode's, timing aside.
    strip = [re.sub(r' \(.*\)$', '', line) for line in vm['results']['clean.err'].splitlines()]
    strip_logged = [re.sub(r' \(.*\)$', '', line)
                    for line in vm['logged']['clean'][1].splitlines()]
    assert strip[1:4] == strip_logged[:3]     # after the ready line: counts, app, loop


def test_live_posture_against_the_simulation_truth(vm):
    frames = vm['live']['clean']
    samples, counts = candump.decode_posture(frames)
    assert counts['bad_crc'] == 0 and counts['incomplete'] == 0
    assert len(samples) == 301
    cycles, counts = candump.decode_status(frames)
    assert len(cycles) == 31 and counts['bad_crc'] == 0
    assert all(c['RejectedCanFrames'] == 0 and c['IncompletePoses'] == 0 for c in cycles)
    # Real time on the bus: the frames span the replay, about 3 s, not an instant. The VM runs
    # under TCG: on a loaded two-core host the 3 s have been seen to stretch to 7.6 s, so the
    # upper bound only catches a stall.
    assert 2.5e6 < samples[-1]['time_us'] - samples[0]['time_us'] < 15e6
    columns = vm['columns']
    rows = [10 * k for k in range(len(samples))]
    settled = [k for k, row in enumerate(rows) if columns['t'][row] >= SETTLE_S]
    worst = 0.0
    for i in range(1, 8):
        errors = [(samples[k][f'theta{i}_deg']
                   - math.degrees(columns[f'true_theta{i}'][rows[k]]) + 180.0) % 360.0 - 180.0
                  for k in settled]
        worst = max(worst, math.sqrt(float(np.mean(np.square(errors)))))
    assert worst < TRUTH_RMS_BOUND_DEG, f'worst joint RMS {worst:.3f} deg'
    print(f'worst joint RMS against the truth after {SETTLE_S} s: {worst:.4f} deg')
    # Tracking once the estimator's first second (initialising) is over.
    assert {s['app_state'] for k, s in enumerate(samples)
            if columns['t'][rows[k]] >= SETTLE_S + 0.1} == {3}


def test_live_robot_that_stops_matches_the_log_mode(vm):
    """After the robot's last pose the silence rule releases the frames (at 1 kHz after
    --pace-timeout), the log mode by their times; nothing arrives meanwhile, so the board
    sends the same frames, the pose fault included."""
    assert vm['results']['stop.rc'].strip() == '0', vm['results']['stop.err']
    live = board_frames(vm['live']['stop'])
    assert live == board_frames(vm['logged']['stop'][0])
    s = summary(vm['results']['stop.err'])
    assert s['board']['on_pose'] == str(STOP_ROW + 1)
    assert s['board']['on_timeout'] == str(ROWS - STOP_ROW - 1)
    assert s['app']['state'] == 'fault' and s['app']['faults'] == 'pose-lost'
    samples, _ = candump.decode_posture(vm['live']['stop'])
    assert samples[-1]['app_state'] == 4
    cycles, _ = candump.decode_status(vm['live']['stop'])
    assert cycles[-1]['PoseFault'] == 1


def test_missing_interface_is_a_clear_usage_error(vm):
    assert vm['results']['missing.rc'].strip() == '2'
    assert vm['results']['missing.err'] == "armpose-sim: CAN interface 'vcan9' not found\n"


def test_sigterm_stops_the_live_board_cleanly(vm):
    """No robot: the board waits for a pose (--start-timeout) until SIGTERM. Meanwhile error
    frames sent on vcan0 reach it through CAN_RAW_ERR_FILTER and set its bus status; a frame
    of another identifier does not pass its filters."""
    assert vm['results']['term.rc'].strip() == '0', vm['results']['term.err']
    lines = vm['results']['term.err'].splitlines()
    assert lines[0] == 'armpose-sim: ready on vcan0'
    assert 'armpose-sim: CAN vcan0: error-passive (t=0.000000 s)' in lines
    assert 'armpose-sim: CAN vcan0: bus-off (t=0.000000 s)' in lines
    assert 'armpose-sim: stopped by a signal after 0 rows' in lines
    s = summary(vm['results']['term.err'])
    assert s['app']['state'] == 'waiting-pose'
    assert s['can']['error_frames'] == '2' and s['can']['bus_off_events'] == '1'
    assert s['can']['error_passive'] == '1' and s['can']['bus_off'] == '1'
    assert s['can']['received'] == '0' and s['can']['filtered'] == '0'


def _kernel_has_can():
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
        return True
    except OSError:
        return False


def test_this_machine_without_socketcan_gets_a_clear_message(static_sim, tmp_path):
    session = tmp_path / 's.csv'
    session.write_text(','.join(candump.POSE_COLUMNS + list(simulate.ADC_COLUMNS)) + '\n')
    if _kernel_has_can():
        # A kernel with SocketCAN: the interface check is what answers.
        result = subprocess.run([str(static_sim), '--adc-replay', str(session), '--can',
                                 'nosuchcan0'], capture_output=True, text=True, timeout=30)
        assert result.returncode == 2
        assert "CAN interface 'nosuchcan0' not found" in result.stderr
        return
    result = subprocess.run([str(static_sim), '--adc-replay', str(session), '--can', 'vcan0'],
                            capture_output=True, text=True, timeout=30)
    assert result.returncode == 2
    assert result.stderr.startswith('armpose-sim: SocketCAN (AF_CAN) is not supported by '
                                    'this kernel')
    assert result.stdout == ''
