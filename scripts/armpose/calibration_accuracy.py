"""The calibration's accuracy across simulated patients, measured: per patient
(armpose.simulate's patient(seed)), a minute of slow reaching calibrated by the C simulator
(armpose-sim --calibrate) and each parameter's error against the patient's truth; then
another slow, fast and wall session of the same patient tracked with that calibration
(--calibration), its worst joint RMS and Q_s RMS after 2 s, and the same sessions tracked
with the nominal settings, for comparison. Prints a Markdown table and the worst of each
column (docs/benchmarks.md).

    python -m armpose.calibration_accuracy --sim build/host/armpose-sim [--patients 12]

The seeds are those of tests/python/test_calibration.py: the calibration session of patient
p is seed p + 100, the tracking sessions seed p + 10.
"""
import argparse
import json
import pathlib
import subprocess
import tempfile

import numpy as np

from armpose import evaluate, quat, session, simulate

CALIBRATION_SEED_OFFSET = 100
TRACKING_SEED_OFFSET = 10
SCENARIOS = ('slow', 'fast', 'wall')
COLUMNS = ('patient', 'shoulder mm', 'upper arm mm', 'forearm mm', 'mount °',
           'points axial / radial mm', 'bias mrad/s', 'worst joint ° slow / fast / wall',
           'Q_s ° slow / fast / wall', 'worst joint ° nominal slow / fast / wall')


def simulate_to(path, scenario, duration, seed, patient):
    columns = simulate.simulate(scenario, duration, seed, **patient)
    session.write_session(path, columns, columns.comments)
    return columns


def measure(sim, workdir, seed):
    """One patient's row: the parameter errors and the calibrated tracking."""
    patient = simulate.patient(seed)
    calibration_session = workdir / f'cal_{seed}.csv'
    calibration_path = workdir / f'cal_{seed}.json'
    columns = simulate_to(calibration_session, 'slow', 60.0, seed + CALIBRATION_SEED_OFFSET,
                          patient)
    run = subprocess.run([str(sim), '--calibrate', '--input', str(calibration_session),
                          '--calibration-out', str(calibration_path)],
                         capture_output=True, text=True)
    if run.returncode != 0:
        return {'seed': seed, 'failed': run.stderr.strip().splitlines()[-1:]}
    cal = json.loads(calibration_path.read_text())
    bias = np.array([columns[f'true_bias_{axis}'][0] for axis in 'xyz'])
    points = [1e3 * np.abs(np.subtract(cal[key], patient[truth]))
              for key, truth in (('accel_a_m', 'accel_a_pos'), ('accel_b_m', 'accel_b_pos'))]
    row = {
        'seed': seed,
        'shoulder': 1e3 * np.abs(np.subtract(cal['shoulder_m'], patient['shoulder'])).max(),
        'upper_arm': 1e3 * abs(cal['upper_arm_m'] - patient['upper_arm']),
        'forearm': 1e3 * abs(cal['forearm_m'] - patient['forearm']),
        'mount': np.rad2deg(quat.angle_between(np.array(cal['mount']),
                                               np.array(patient['mount']))),
        'axial': max(error[2] for error in points),
        'radial': max(error[:2].max() for error in points),
        'bias': 1e3 * np.abs(np.subtract(cal['gyro_bias_radps'], bias)).max(),
        'joint': [], 'qs': [], 'nominal': [],
    }
    for scenario in SCENARIOS:
        session_path = workdir / f'{scenario}_{seed}.csv'
        posture_path = workdir / f'{scenario}_{seed}_posture.csv'
        tracked = simulate_to(session_path, scenario, 20.0, seed + TRACKING_SEED_OFFSET, patient)
        for calibration in ([str(calibration_path)], []):
            options = ['--calibration', *calibration] if calibration else []
            subprocess.run([str(sim), '--input', str(session_path), '--output',
                            str(posture_path), *options, '--quiet'], check=True)
            m = evaluate.evaluate(tracked, session.read_posture(posture_path), settle_s=2.0)
            if calibration:
                row['joint'].append(max(m['joint_rms_deg'].values()))
                row['qs'].append(m['qs_error_rms_deg'])
            else:
                row['nominal'].append(max(m['joint_rms_deg'].values()))
    return row


def format_row(label, row):
    return '| ' + ' | '.join([
        label, f"{row['shoulder']:.3f}", f"{row['upper_arm']:.3f}", f"{row['forearm']:.3f}",
        f"{row['mount']:.3f}", f"{row['axial']:.2f} / {row['radial']:.2f}", f"{row['bias']:.3f}",
        ' / '.join(f'{value:.3f}' for value in row['joint']),
        ' / '.join(f'{value:.3f}' for value in row['qs']),
        ' / '.join(f'{value:.1f}' for value in row['nominal'])]) + ' |'


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m armpose.calibration_accuracy',
                                     description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--sim', required=True, help='the armpose-sim to measure')
    parser.add_argument('--patients', type=int, default=12, help='patients 1..N (default 12)')
    parser.add_argument('--workdir', help='where the sessions go (default: a temporary one)')
    args = parser.parse_args(argv)
    print('| ' + ' | '.join(COLUMNS) + ' |')
    print('|' + ' --- |' * len(COLUMNS))
    rows, failed = [], []
    with tempfile.TemporaryDirectory() as scratch:
        workdir = pathlib.Path(args.workdir or scratch)
        workdir.mkdir(parents=True, exist_ok=True)
        for seed in range(1, args.patients + 1):
            row = measure(args.sim, workdir, seed)
            if 'failed' in row:
                failed.append(seed)
                print(f'| {seed} | calibration refused: {" ".join(row["failed"])} |', flush=True)
                continue
            rows.append(row)
            print(format_row(str(seed), row), flush=True)
    if rows:
        worst = {key: max(row[key] for row in rows)
                 for key in ('shoulder', 'upper_arm', 'forearm', 'mount', 'axial', 'radial',
                             'bias')}
        worst['joint'] = [max(row['joint'][i] for row in rows) for i in range(len(SCENARIOS))]
        worst['qs'] = [max(row['qs'][i] for row in rows) for i in range(len(SCENARIOS))]
        worst['nominal'] = [max(row['nominal'][i] for row in rows)
                            for i in range(len(SCENARIOS))]
        print(format_row('**worst**', worst))
    if failed:
        raise SystemExit(f'calibration refused for patients {failed}')


if __name__ == '__main__':
    main()
