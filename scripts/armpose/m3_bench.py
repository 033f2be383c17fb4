"""`make bench-m3`: the Cortex-M3 cost of the 1 kHz step, fixed point against soft-float.

Replays the simulated 20 s fast session of the other benchmarks (seed 1) on QEMU's
mps2-an385 (a Cortex-M3, no FPU) through four images: the fixed-point build (ARITH=fixed) and
the float build compiled soft-float, each plain (the whole step, mean and max, its stack)
and with the estimator's stage hooks (the breakdown). Counts come from the MPS2's 25 MHz
timer under -icount shift=0, one count per 40 instructions (emu/m3/mps2_counter.h): the
means are over ~20,000 steps, the maxima are to +-40. The ratio and the headroom at 72 MHz
follow, with one instruction per cycle as the optimistic bound for a Cortex-M3 (flash wait
states and multi-cycle divisions and long multiplies only add to both builds).
"""
import argparse
import pathlib

from . import emu, session, simulate

SCENARIO, DURATION_S, SEED = 'fast', 20.0, 1
MACHINE = 'mps2-an385'
M3_HZ, STEP_HZ = 72e6, 1000.0


def run_bench(elf, work, session_name, build):
    output = f'm3_{build}_posture.csv'
    return emu.bench_lines(elf, ['--input', session_name, '--output', output, '--bench',
                                 '--quiet'], work, 'm3_', timeout=1200, machine=MACHINE)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for build in ('fixed', 'softfloat'):
        parser.add_argument(f'--{build}-elf', required=True)
        parser.add_argument(f'--{build}-profile-elf', required=True)
    parser.add_argument('--workdir', default='build/bench')
    args = parser.parse_args()
    missing = emu.missing_tools_message()
    if missing:
        raise SystemExit(missing)
    work = pathlib.Path(args.workdir)
    work.mkdir(parents=True, exist_ok=True)
    name = 'm3_session.csv'
    columns = simulate.simulate(SCENARIO, DURATION_S, SEED)
    session.write_session(work / name, columns, columns.comments)

    means = {}
    for build in ('fixed', 'softfloat'):
        for elf in (getattr(args, f'{build}_elf'), getattr(args, f'{build}_profile_elf')):
            for line in run_bench(pathlib.Path(elf).resolve(), work, name, build):
                print(line)
                figure, _, rest = line.partition(': ')
                if figure == f'm3_{build}_step_instructions_mean':
                    means[build] = float(rest.split()[0])
    ratio = means['fixed'] / means['softfloat']
    print(f'm3_fixed_to_softfloat_ratio: {ratio:.3f} (bar <= 0.4)')
    for build in ('fixed', 'softfloat'):
        load = means[build] * STEP_HZ / M3_HZ * 100.0
        print(f'm3_{build}_core_percent_at_72mhz: {load:.1f} % '
              f'(one instruction per cycle; headroom {100.0 - load:.1f} %)')


if __name__ == '__main__':
    main()
