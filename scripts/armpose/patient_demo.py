"""`make demo`, second part: a realistic patient, calibrated on one session and tracked on
another, with the nominal settings and with the calibration side by side.

    python -m armpose.patient_demo --sim build/host/armpose-sim --workdir build/demo

The patient is simulate.patient(SEED): lengths, the shoulder away from the robot's origin,
the board turned on the arm and its points off the humeral axis. A minute of slow reaching
is calibrated (armpose-sim --calibrate); a 20 s session of each scenario is then replayed
with nothing but the nominal settings and with --calibration.
"""
import argparse
import json
import pathlib
import subprocess
import sys
import time

import numpy as np

from . import evaluate, quat, session, simulate

SEED = 2
CALIBRATION_SEED, TRACKING_SEED = 101, 11


def describe(patient):
    shoulder = 1e3 * np.asarray(patient['shoulder'])
    turn = np.rad2deg(quat.angle_between(np.asarray(patient['mount']),
                                         np.array([1.0, 0.0, 0.0, 0.0])))
    radial = [1e3 * float(np.hypot(*patient[key][:2])) for key in ('accel_a_pos', 'accel_b_pos')]
    return (f"upper arm {patient['upper_arm']:.3f} m, forearm {patient['forearm']:.3f} m, "
            f"shoulder ({shoulder[0]:.0f}, {shoulder[1]:.0f}, {shoulder[2]:.0f}) mm from the "
            f"robot's origin, board turned {turn:.1f} deg, points {radial[0]:.0f} and "
            f"{radial[1]:.0f} mm off the humeral axis")


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m armpose.patient_demo',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--sim', required=True, help='the armpose-sim binary')
    parser.add_argument('--workdir', default='build/demo')
    args = parser.parse_args(argv)
    work = pathlib.Path(args.workdir)
    work.mkdir(parents=True, exist_ok=True)
    patient = simulate.patient(SEED)
    print(f'patient {SEED}: {describe(patient)}')

    calibration_session = work / 'patient_calibration_session.csv'
    calibration_file = work / 'patient_calibration.json'
    columns = simulate.simulate('slow', 60.0, CALIBRATION_SEED, **patient)
    session.write_session(calibration_session, columns, columns.comments)
    started = time.perf_counter()
    run = subprocess.run([args.sim, '--calibrate', '--input', str(calibration_session),
                          '--calibration-out', str(calibration_file), '--quiet'],
                         capture_output=True, text=True)
    if run.returncode != 0:
        sys.stderr.write(run.stderr)
        return run.returncode
    print(f'calibrated on 60 s of slow reaching in {time.perf_counter() - started:.2f} s '
          f'({calibration_file}):')
    errors = evaluate.calibration_errors(json.loads(calibration_file.read_text()),
                                         evaluate.session_truth(columns))
    print(evaluate.format_calibration(errors).lstrip('\n'))

    print('\ntracking other sessions of the same patient (20 s, RMS after 2 s):')
    print(f"  {'scenario':<9} {'worst joint, nominal':>21} {'calibrated':>11}"
          f" {'Q_s, nominal':>13} {'calibrated':>11}")
    for scenario in ('slow', 'fast', 'wall'):
        path = work / f'patient_{scenario}.csv'
        columns = simulate.simulate(scenario, 20.0, TRACKING_SEED, **patient)
        session.write_session(path, columns, columns.comments)
        figures = []
        for label, options in (('nominal', []), ('calibrated', ['--calibration',
                                                                str(calibration_file)])):
            posture = work / f'patient_{scenario}_{label}.csv'
            subprocess.run([args.sim, '--input', str(path), '--output', str(posture),
                            '--quiet', *options], check=True)
            m = evaluate.evaluate(columns, session.read_posture(posture), settle_s=2.0)
            figures.append((max(m['joint_rms_deg'].values()), m['qs_error_rms_deg']))
        (joint_n, qs_n), (joint_c, qs_c) = figures
        print(f'  {scenario:<9} {joint_n:>17.3f} deg {joint_c:>7.3f} deg'
              f' {qs_n:>9.3f} deg {qs_c:>7.3f} deg')
    return 0


if __name__ == '__main__':
    sys.exit(main())
