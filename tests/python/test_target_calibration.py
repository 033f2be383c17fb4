"""The calibration on the emulated Cortex-M4F (armpose-emu-calibration.elf) against the host's
armpose-sim --calibrate on the same 60 s session: the same code, the same fit. The two libms
differ in the last bit of sinf and atan2f, which the fit's convergence absorbs: the lengths
agree to the micrometre the image prints."""
import json
import pathlib
import subprocess

import pytest

from armpose import emu, session, simulate

ROOT = pathlib.Path(__file__).resolve().parents[2]
ELF = ROOT / 'build/target-emu/armpose-emu-calibration.elf'
HOST_SIM = ROOT / 'build/host/armpose-sim'


def make(target):
    result = subprocess.run(['make', '--no-print-directory', '-C', str(ROOT), target],
                            capture_output=True, text=True, timeout=600)
    if result.returncode != 0:
        pytest.fail(f'make {target} failed:\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}')


@pytest.fixture(scope='module')
def fitted(tmp_path_factory):
    missing = emu.missing_tools_message()
    if missing:
        pytest.fail(missing)
    make(str(ELF.relative_to(ROOT)))
    make(str(HOST_SIM.relative_to(ROOT)))
    work = tmp_path_factory.mktemp('target_calibration')
    columns = simulate.simulate('slow', 60.0, 101, **simulate.patient(1))
    session.write_session(work / 'cal.csv', columns, columns.comments)
    subprocess.run([str(HOST_SIM), '--calibrate', '--input', str(work / 'cal.csv'),
                    '--calibration-out', str(work / 'cal.json'), '--quiet'], check=True)
    run = emu.run(ELF, ['--input', 'cal.csv'], cwd=work, timeout=1200)
    assert run.returncode == 0, run.stderr
    return json.loads((work / 'cal.json').read_text()), emu.figures(run.stdout)


def test_target_fit_is_the_hosts(fitted):
    host, target = fitted
    assert target['m4f_calibration_good'] == 1
    assert target['m4f_calibration_samples_used'] == host['samples_used'] == 60000
    assert abs(target['m4f_calibration_upper_arm_um'] - 1e6 * host['upper_arm_m']) <= 1.0
    assert abs(target['m4f_calibration_forearm_um'] - 1e6 * host['forearm_m']) <= 1.0


def test_target_cost_is_counted(fitted):
    _, target = fitted
    # Every sample's collection is a few hundred instructions, and the fit, whose passes
    # the tick counted, is one pass's worth (tens of millions) times their number.
    assert 200 <= target['m4f_calibration_add_instructions_mean'] <= 2000
    assert 20 <= target['m4f_calibration_solve_passes'] <= 400
    per_pass = (target['m4f_calibration_solve_instructions']
                / target['m4f_calibration_solve_passes'])
    assert 5e6 <= per_pass <= 5e7
    assert target['m4f_calibration_store_bytes'] < 96 * 1024
