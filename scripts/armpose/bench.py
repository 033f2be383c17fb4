"""`make bench`: speed and memory, one `name: value unit` line each.

Runs the in-memory estimator benchmark and the replay binary on a simulated 20 s fast
session, and the float64 twin on the first seconds of the same file for the ratio; then the
calibration (armpose-sim --calibrate) on a simulated 60 s slow session of a realistic patient.
"""
import argparse
import pathlib
import re
import shutil
import subprocess
import time

from . import session, simulate, twin

TWIN_SECONDS = 2.0


def best_of(count, run):
    best = float('inf')
    for _ in range(count):
        start = time.perf_counter()
        run()
        best = min(best, time.perf_counter() - start)
    return best


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sim', required=True)
    parser.add_argument('--bench', required=True)
    parser.add_argument('--workdir', default='build/bench')
    args = parser.parse_args()
    work = pathlib.Path(args.workdir)
    work.mkdir(parents=True, exist_ok=True)
    path = work / 'fast.csv'
    columns = simulate.simulate('fast', 20.0, 1)
    session.write_session(path, columns, columns.comments)
    samples = len(columns['t'])

    lines = subprocess.run([args.bench, str(path)], check=True, capture_output=True,
                           text=True).stdout.splitlines()
    for line in lines:
        print(line)
    estimator_rate = float(next(l for l in lines if l.startswith('host_estimator')).split()[1])

    if shutil.which('valgrind'):
        # Instructions are repeatable where seconds on a shared VM are not.
        out = work / 'callgrind.out'
        # The release build is optimised across files: the compiler may specialise
        # estimator_update into a clone (estimator_update.constprop.0). Exactly one copy
        # must exist: callgrind's toggle would stop counting inside a nested second one.
        symbols = subprocess.run(['nm', args.bench], check=True, capture_output=True,
                                 text=True).stdout.split()
        step = [name for name in symbols if re.fullmatch(r'estimator_update(\..+)?', name)]
        if len(step) != 1:
            raise SystemExit(f'{args.bench}: want one estimator_update, found {step}')
        subprocess.run(['valgrind', '--tool=callgrind', f'--callgrind-out-file={out}',
                        f'--toggle-collect={step[0]}', args.bench, str(path), '--once'],
                       check=True, capture_output=True)
        totals = re.search(r'^summary:\s+(\d+)', out.read_text(), re.MULTILINE)
        if totals is None or int(totals.group(1)) == 0:
            raise SystemExit(f'{out}: callgrind counted nothing in estimator_update')
        print(f'host_estimator_instructions_per_step: {int(totals.group(1)) / samples:.0f} '
              'instructions (x86-64, callgrind)')

    def replay():
        subprocess.run([args.sim, '--input', str(path), '--output', str(work / 'posture.csv'),
                        '--quiet'], check=True)
    sim_rate = samples / best_of(5, replay)
    print(f'host_sim_samples_per_s: {sim_rate:.0f} samples/s')

    count = int(TWIN_SECONDS * 1000) + 1
    head = {name: values[:count] for name, values in columns.items()}
    twin_rate = count / best_of(1, lambda: twin.run(head))
    print(f'twin_samples_per_s: {twin_rate:.0f} samples/s')
    print(f'twin_speed_ratio: {sim_rate / twin_rate:.0f} x (armpose-sim over the twin)')
    print(f'estimator_twin_speed_ratio: {estimator_rate / twin_rate:.0f} x')

    calibration = work / 'calibration.csv'
    columns = simulate.simulate('slow', 60.0, 101, **simulate.patient(1))
    session.write_session(calibration, columns, columns.comments)

    def calibrate():
        subprocess.run([args.sim, '--calibrate', '--input', str(calibration),
                        '--calibration-out', str(work / 'calibration.json'), '--quiet'],
                       check=True)
    print(f'host_calibration_s: {best_of(3, calibrate):.2f} s (60 s session: reading it, '
          'collecting, the fit)')


if __name__ == '__main__':
    main()
