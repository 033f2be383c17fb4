"""The board's calibration end to end on the emulated Cortex-M4F
(armpose-emu-board-calibration.elf, emu/emu_board_calibration.c): the application
collects a simulated minute of a patient while it tracks, fits it, accepts the result,
saves the settings and boots again from the same flash, and what it boots with is the
host board mode's calibration (test_board_calibration.py's run: the same request time, the
same 55 s), read from its CAN frames."""
import pathlib
import re
import subprocess

import pytest

import test_board_calibration as board
from test_board_calibration import accepted, binary, work  # noqa: F401 (fixtures)
from armpose import emu

ROOT = pathlib.Path(__file__).resolve().parents[2]
ELF = ROOT / 'build/target-emu/armpose-emu-board-calibration.elf'
# The host's StartCalibration arrives before the frame of row 201 (0-based).
START_ROW = 201
FIGURE = re.compile(r'^(emu_\w+): (-?\d+)', re.MULTILINE)


@pytest.fixture(scope='module')
def emulated(work):
    missing = emu.missing_tools_message()
    if missing:
        pytest.fail(missing)
    subprocess.run(['make', '--no-print-directory', '-C', str(ROOT),
                    str(ELF.relative_to(ROOT))], check=True, capture_output=True, timeout=600)
    run = emu.run(ELF, ['--input', work['session'].name, '--seconds', str(int(board.COLLECT_S)),
                        '--start-row', str(START_ROW)], cwd=work['dir'], timeout=1200)
    assert run.returncode == 0, run.stderr
    return {name: int(value) for name, value in FIGURE.findall(run.stdout)}


def test_the_target_collects_solves_stores_and_boots_with_it(emulated):
    assert emulated['emu_boot_source'] == 1          # an erased flash: the defaults
    assert emulated['emu_state_after_rows'] == 2     # the 55 s were collected: solving
    assert emulated['emu_state_after_solve'] == 3
    assert emulated['emu_calibration_good'] == 1
    assert emulated['emu_calibration_samples_used'] == 55050
    assert emulated['emu_save'] == 0
    assert emulated['emu_restart_source'] == 0       # the restart read the saved record


def test_the_target_boots_with_the_host_boards_calibration(work, accepted, emulated):
    """The host's result frames carry 1e-5 m and 2e-6 per quaternion component; the two
    libms differ in the last bits of sinf and atan2f, which the fit absorbs."""
    record, _ = board.result_of(accepted['out'])
    truth = work['truth']
    um = lambda name: emulated[f'emu_settings_{name}'] * 1e-6
    assert um('upper_arm') == pytest.approx(record['upper_arm_m'], abs=2e-5)
    assert um('forearm') == pytest.approx(record['forearm_m'], abs=2e-5)
    for axis, key in enumerate('xyz'):
        assert um(f'shoulder_{key}') == pytest.approx(record['shoulder_m'][axis], abs=2e-5)
        assert um(f'shoulder_{key}') == pytest.approx(truth['shoulder'][axis], abs=5e-4)
    for i in range(4):
        assert emulated[f'emu_settings_mount_q{i}'] * 1e-6 == pytest.approx(
            record['mount'][i], abs=1e-5)
    assert um('upper_arm') == pytest.approx(truth['upper_arm'][0], abs=3e-4)
    assert um('forearm') == pytest.approx(truth['forearm'][0], abs=3e-4)
