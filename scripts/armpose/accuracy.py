"""The accuracy table of docs/benchmarks.md, measured: each row a scenario and configuration,
each figure the worst over seeds 1-5 of 20 s sessions (armpose.simulate), replayed by the C
simulator and scored by armpose.evaluate (RMS after 2 s). Prints the table's rows in its
Markdown form. With --fixed-sim, the fixed-point build's table too: the same default
sessions through both simulators, each figure of either build and the worst joint's RMS
difference between them.

    python -m armpose.accuracy --sim build/host/armpose-sim [--fixed-sim SIM] [--workdir DIR]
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


SETTLE_S = 2.0
FIXED_SCENARIOS = ('slow', 'fast', 'wall')


def replay(sim, workdir, scenario, seed, options, name='posture'):
    """The session of (scenario, seed) through sim: its columns and the posture file read."""
    columns = simulate.simulate(scenario, 20.0, seed)
    session_path = workdir / f'{scenario}_{seed}.csv'
    posture_path = workdir / f'{scenario}_{seed}_{name}.csv'
    session.write_session(session_path, columns, columns.comments)
    subprocess.run([str(sim), '--input', str(session_path), '--output', str(posture_path),
                    '--quiet', *options], check=True)
    return columns, session.read_posture(posture_path)


def measure(sim, workdir, scenario, seed, options):
    columns, posture = replay(sim, workdir, scenario, seed, options)
    return evaluate.evaluate(columns, posture, settle_s=SETTLE_S)


def fixed_row(sim, fixed_sim, workdir, scenario):
    """| scenario | worst joint float | fixed | fixed - float | Q_s RMS | Q_s max | bias |"""
    figures = []
    for seed in SEEDS:
        columns, float_posture = replay(sim, workdir, scenario, seed, ())
        _, fixed_posture = replay(fixed_sim, workdir, scenario, seed, (), name='fixed')
        builds = [evaluate.evaluate(columns, p, settle_s=SETTLE_S)
                  for p in (float_posture, fixed_posture)]
        difference = evaluate.joint_difference_rms_deg(fixed_posture, float_posture, SETTLE_S)
        figures.append((builds, max(difference.values())))
    def worst(build, key):
        return max(builds[build][key] for builds, _ in figures)
    def worst_joint(build):
        return max(max(builds[build]['joint_rms_deg'].values()) for builds, _ in figures)
    cells = [scenario, f'{worst_joint(0):.3f}', f'{worst_joint(1):.3f}',
             f'{max(d for _, d in figures):.5f}',
             f"{worst(0, 'qs_error_rms_deg'):.3f} / {worst(1, 'qs_error_rms_deg'):.3f}",
             f"{worst(0, 'qs_error_max_deg'):.3f} / {worst(1, 'qs_error_max_deg'):.3f}",
             f"{worst(0, 'bias_error_rms_rad_s'):.1e} / {worst(1, 'bias_error_rms_rad_s'):.1e}"]
    return '| ' + ' | '.join(cells) + ' |'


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
    parser.add_argument('--fixed-sim', help='the fixed-point armpose-sim to compare with it')
    parser.add_argument('--workdir', help='where the sessions go (default: a temporary one)')
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        workdir = pathlib.Path(args.workdir or scratch)
        workdir.mkdir(parents=True, exist_ok=True)
        for scenario, configuration, options in ROWS:
            runs = [measure(args.sim, workdir, scenario, seed, options) for seed in SEEDS]
            print(format_row(scenario, configuration, worst_row(runs)), flush=True)
        if args.fixed_sim:
            print()
            for scenario in FIXED_SCENARIOS:
                print(fixed_row(args.sim, args.fixed_sim, workdir, scenario), flush=True)


if __name__ == '__main__':
    main()
