"""The accuracy table of docs/benchmarks.md, measured: each row a scenario and configuration,
each figure the worst over seeds 1-5 of 20 s sessions (armpose.simulate), replayed by the C
simulator and scored by armpose.evaluate (RMS after 2 s). Prints the table's rows in its
Markdown form.

    python -m armpose.accuracy --sim build/host/armpose-sim [--workdir DIR]
"""
import argparse
import pathlib
import subprocess
import tempfile

from armpose import evaluate, session, simulate

SEEDS = (1, 2, 3, 4, 5)
ROWS = (
    ('slow', 'default', ()),
    ('fast', 'default', ()),
    ('fast', 'inversion off (`--sensor-filter-hz 0,0`)', ('--sensor-filter-hz', '0,0')),
    ('wall', 'default', ()),
    ('wall', 'gate off (`--no-gate`)', ('--no-gate',)),
)


def measure(sim, workdir, scenario, seed, options):
    columns = simulate.simulate(scenario, 20.0, seed)
    session_path = workdir / f'{scenario}_{seed}.csv'
    posture_path = workdir / f'{scenario}_{seed}_posture.csv'
    session.write_session(session_path, columns, columns.comments)
    subprocess.run([str(sim), '--input', str(session_path), '--output', str(posture_path),
                    '--quiet', *options], check=True)
    return evaluate.evaluate(columns, session.read_posture(posture_path), settle_s=2.0)


def worst_row(runs):
    joints = [max(run['joint_rms_deg'][f'theta{i}'] for run in runs) for i in range(1, 8)]
    def worst(key):
        return max(run[key] for run in runs)
    return (joints, worst('qs_error_rms_deg'), worst('qs_error_max_deg'),
            worst('bias_error_rms_components_rad_s'), worst('bias_error_rms_rad_s'),
            worst('bias_settle_time_s'))


def format_row(scenario, configuration, figures):
    joints, qs_rms, qs_max, bias_pooled, bias_norm, settle = figures
    cells = [scenario, configuration, *(f'{value:.3f}' for value in joints), f'{qs_rms:.3f}',
             f'{qs_max:.3f}', f'{bias_pooled:.1e} / {bias_norm:.1e}', f'{settle:.2f}']
    return '| ' + ' | '.join(cells) + ' |'


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m armpose.accuracy', description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--sim', required=True, help='the armpose-sim to measure')
    parser.add_argument('--workdir', help='where the sessions go (default: a temporary one)')
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        workdir = pathlib.Path(args.workdir or scratch)
        workdir.mkdir(parents=True, exist_ok=True)
        for scenario, configuration, options in ROWS:
            runs = [measure(args.sim, workdir, scenario, seed, options) for seed in SEEDS]
            print(format_row(scenario, configuration, worst_row(runs)), flush=True)


if __name__ == '__main__':
    main()
