"""`make bench-target`: the Cortex-M4F cost of the 1 kHz step, one `name: value unit` line each.

Replays a simulated 20 s fast session (seed 1, the host benchmark's) on the emulated
STM32F405 three times: the plain image for the whole step (instructions per estimator_update,
mean and max; the stack it uses, painted), the profiling image for the per-stage breakdown and
the sensor front end, and the board bench image in ADC mode for one 1 kHz frame of the board
loop: app_step, the hand pose received over CAN, the posture and status published at their
rates, and their sum (emu/emu_board_bench.h). The calibration image collects a simulated
60 s slow session of a realistic patient (simulate.patient(1)) and fits it: instructions per
collected sample, for the fit and in total (emu/emu_calibration_bench.c). Every count is exact and repeatable: QEMU runs
with -icount shift=0 and the image counts with TIM2, which QEMU clocks at one count per
instruction there (emu/emu_counter.h). Then the image's flash, static RAM and
-fstack-usage worst path.
"""
import argparse
import pathlib

from . import emu, session, simulate, target_report

SCENARIO, DURATION_S, SEED = 'fast', 20.0, 1
# The calibration's session: the host benchmark's (bench.py).
CALIBRATION_PATIENT, CALIBRATION_DURATION_S, CALIBRATION_SEED = 1, 60.0, 101


def run_bench(elf, work, name, mode=()):
    output = 'm4f_posture_adc.csv' if mode else 'm4f_posture.csv'
    return emu.bench_lines(elf, [*mode, '--input', name, '--output', output, '--bench',
                                 '--quiet'], work, 'm4f_', timeout=600)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--elf', required=True)
    parser.add_argument('--profile-elf', required=True)
    parser.add_argument('--board-elf', required=True)
    parser.add_argument('--calibration-elf', required=True)
    parser.add_argument('--su-dir', required=True)
    parser.add_argument('--objdump', default='arm-none-eabi-objdump')
    parser.add_argument('--size', default='arm-none-eabi-size')
    parser.add_argument('--workdir', default='build/bench')
    args = parser.parse_args()
    missing = emu.missing_tools_message()
    if missing:
        raise SystemExit(missing)
    work = pathlib.Path(args.workdir)
    work.mkdir(parents=True, exist_ok=True)
    name = 'm4f_session.csv'
    columns = simulate.simulate(SCENARIO, DURATION_S, SEED)
    session.write_session(work / name, columns, columns.comments)

    for line in run_bench(pathlib.Path(args.elf).resolve(), work, name):
        print(line)
    for line in run_bench(pathlib.Path(args.profile_elf).resolve(), work, name):
        print(line)
    for line in run_bench(pathlib.Path(args.board_elf).resolve(), work, name, ['--adc']):
        print(line)
    calibration = 'm4f_calibration.csv'
    columns = simulate.simulate('slow', CALIBRATION_DURATION_S, CALIBRATION_SEED,
                                **simulate.patient(CALIBRATION_PATIENT))
    session.write_session(work / calibration, columns, columns.comments)
    for line in emu.bench_lines(pathlib.Path(args.calibration_elf).resolve(),
                                ['--input', calibration], work, 'm4f_', timeout=1200):
        print(line)
    for line in target_report.report(args.elf, args.su_dir, args.objdump, args.size,
                                     ['estimator_update']):
        print(line)


if __name__ == '__main__':
    main()
