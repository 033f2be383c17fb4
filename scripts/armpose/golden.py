"""Writes the C tests' golden vectors: a short simulated session through the float64 twin.

    python -m armpose.golden --output-dir tests/golden

Each file holds, per sample, the estimator inputs (rounded to float32, as the C code sees
them) and the twin's outputs. Regenerate only when the estimator's behaviour is meant to
change; the C test compares against these files.
"""
import argparse
import pathlib

import numpy as np

from . import simulate, twin

INPUTS = ['t'] + twin.SESSION_INPUTS
OUTPUTS = ['qs0', 'qs1', 'qs2', 'qs3', 'theta1', 'theta2', 'theta3', 'theta4', 'theta5',
           'theta6', 'theta7', 'bias_x', 'bias_y', 'bias_z', 'flags']
CASES = {'fast.csv': ('fast', 7, 2.0), 'wall.csv': ('wall', 11, 3.0)}


def golden_table(scenario, seed, duration_s):
    columns = simulate.simulate(scenario, duration_s, seed)
    if isinstance(columns, tuple):
        columns = columns[0]
    inputs = {name: np.asarray(columns[name], dtype=float) for name in INPUTS}
    for name in twin.SESSION_INPUTS:
        inputs[name] = inputs[name].astype(np.float32).astype(float)
    outputs = twin.run(inputs)
    return inputs, outputs


def write(path, inputs, outputs):
    header = ','.join(INPUTS + ['expected_' + name for name in OUTPUTS])
    table = np.column_stack([inputs[n] for n in INPUTS] + [outputs[n] for n in OUTPUTS])
    formats = ['%.6f'] + ['%.9g'] * (len(INPUTS) - 1) + ['%.9g'] * (len(OUTPUTS) - 1) + ['%d']
    np.savetxt(path, table, fmt=formats, delimiter=',', header=header, comments='')


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--output-dir', default='tests/golden')
    args = parser.parse_args()
    out = pathlib.Path(args.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name, (scenario, seed, duration) in CASES.items():
        inputs, outputs = golden_table(scenario, seed, duration)
        write(out / name, inputs, outputs)
        print(f'{out / name}: {scenario} seed {seed}, {len(inputs["t"])} rows')


if __name__ == '__main__':
    main()
