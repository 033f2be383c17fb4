"""The Cortex-M3 images (QEMU mps2-an385, no FPU; mk/m3.mk) against the host builds on the
same simulated sessions, and their instruction counter.

The fixed-point image must write exactly the host fixed build's posture file: its arithmetic
is integer, the same C on both, and the float boundary (the session's doubles rounded to the
Q formats, the outputs back to float) is IEEE float on both. The soft-float image runs the
float build with libgcc's IEEE single-precision routines, which round as the host's SSE does;
the step calls no libm function that could differ (firmware/arctangent.c, correctly rounded
sqrtf). Its files came out byte-identical on these sessions; the test holds them to
test_target.py's 1e-6 per value, for the reason given there (the rare sinf/cosf path).

These tests fail, not skip, when the cross toolchain or QEMU is missing: `make test` installs
them (scripts/apt-packages.txt)."""
import pathlib
import subprocess

import pytest

from armpose import emu, session, simulate

ROOT = pathlib.Path(__file__).resolve().parents[2]
FIXED_ELF = ROOT / 'build/target-m3-fixed/armpose-m3.elf'
SOFTFLOAT_ELF = ROOT / 'build/target-m3-softfloat/armpose-m3.elf'
HOST_FIXED = ROOT / 'build/host-fixed-san/armpose-sim'
HOST_FLOAT = ROOT / 'build/host-san/armpose-sim'
MACHINE = 'mps2-an385'
DURATION_S = 2.0
TOLERANCE = 1e-6


def make(*args):
    result = subprocess.run(['make', '--no-print-directory', '-C', str(ROOT), *args],
                            capture_output=True, text=True, timeout=900)
    if result.returncode != 0:
        pytest.fail(f'make {" ".join(args)} failed:\n{result.stdout[-3000:]}\n'
                    f'{result.stderr[-3000:]}')


@pytest.fixture(scope='module')
def images():
    missing = emu.missing_tools_message()
    if missing:
        pytest.fail(missing)
    make(str(FIXED_ELF.relative_to(ROOT)), str(SOFTFLOAT_ELF.relative_to(ROOT)),
         str(HOST_FLOAT.relative_to(ROOT)))
    make('ARITH=fixed', str(HOST_FIXED.relative_to(ROOT)))
    return {'fixed': FIXED_ELF, 'softfloat': SOFTFLOAT_ELF}


@pytest.fixture(scope='module')
def work(tmp_path_factory):
    path = tmp_path_factory.mktemp('m3')
    for scenario, seed in (('fast', 3), ('wall', 1)):
        columns = simulate.simulate(scenario, DURATION_S, seed)
        session.write_session(path / f'{scenario}.csv', columns, columns.comments)
    return path


def replay(images, work, build, scenario, bench=False):
    """(host posture lines, M3 posture lines, M3 stdout)."""
    host = HOST_FIXED if build == 'fixed' else HOST_FLOAT
    name = f'{scenario}_{build}'
    subprocess.run([str(host), '--input', f'{scenario}.csv', '--output', f'{name}_host.csv',
                    '--quiet'], cwd=work, check=True, timeout=120, capture_output=True)
    args = ['--input', f'{scenario}.csv', '--output', f'{name}_m3.csv', '--quiet']
    result = emu.run(images[build], args + (['--bench'] if bench else []), cwd=work,
                     timeout=300, machine=MACHINE)
    assert result.returncode == 0, result.stderr
    return ((work / f'{name}_host.csv').read_text().splitlines(),
            (work / f'{name}_m3.csv').read_text().splitlines(), result.stdout)


@pytest.mark.parametrize('scenario', ['fast', 'wall'])
def test_m3_fixed_writes_the_hosts_file(images, work, scenario):
    host, target, _ = replay(images, work, 'fixed', scenario)
    assert len(target) == int(DURATION_S * 1000) + 2
    assert target == host


@pytest.mark.parametrize('scenario', ['fast', 'wall'])
def test_m3_softfloat_matches_the_host_float_build(images, work, scenario):
    host, target, _ = replay(images, work, 'softfloat', scenario)
    assert len(target) == len(host) == int(DURATION_S * 1000) + 2
    assert target[0] == host[0]
    worst = 0.0
    for h, t in zip(host[1:], target[1:]):
        hf, tf = h.split(','), t.split(',')
        assert tf[0] == hf[0] and tf[-1] == hf[-1]
        worst = max([worst] + [abs(float(a) - float(b)) for a, b in zip(hf[1:-1], tf[1:-1])])
    assert worst <= TOLERANCE


@pytest.mark.parametrize('build', ['fixed', 'softfloat'])
def test_m3_counter_counts_instructions(images, work, build):
    result = emu.run(images[build], ['--calibrate'], cwd=work, timeout=60, machine=MACHINE)
    assert result.returncode == 0, result.stderr
    figures = emu.figures(result.stdout)
    # The MPS2's 25 MHz clock against 1 ns per instruction: one count per 40 instructions
    # (the image itself refuses a counter off by more than a count); SysTick, on the same
    # clock, is the independent check of the rate.
    assert abs(figures['calibration_tim2_counts'] - figures['calibration_instructions']) <= 40
    assert figures['calibration_systick_ticks_per_1000_instructions'] == 25


@pytest.mark.parametrize('build', ['fixed', 'softfloat'])
def test_m3_bench_figures_are_sane(images, work, build):
    _, _, stdout = replay(images, work, build, 'fast', bench=True)
    figures = emu.figures(stdout)
    prefix = f'm3_{build}_'
    assert figures[prefix + 'steps_measured'] == int(DURATION_S * 1000)
    mean, peak = figures[prefix + 'step_instructions_mean'], figures[prefix + 'step_instructions_max']
    assert 1000 < mean <= peak
    assert figures[prefix + 'initial_fit_instructions'] > mean
    assert 0 < figures[prefix + 'step_stack_bytes'] < figures[prefix + 'stack_size_bytes']
