"""Writes the sensor front end's golden vectors: raw ADC sums and their float64 decode.

    python -m armpose.frontend_golden --output tests/golden/frontend.csv

Each case is a slice of a simulated session (armpose.simulate, noise and saturation on): the
14 adc_* sums and the SI columns as `simulate.decode` computes them, which the C front end's
default configuration must reproduce (tests/test_sensor_frontend.c). The slices are where the
signals are interesting: a fast reach in motion, a wall impact (accelerometers clipped at
their range), and a fast reach at another oversampling factor. Regenerate only when the
simulator's front end is meant to change.
"""
import argparse
import pathlib

import numpy as np

from . import simulate

SI_COLUMNS = ([f'acc_{p}_{a}' for p in 'ab' for a in simulate.XYZ]
              + [f'gyro_{a}' for a in simulate.XYZ])
# name: (scenario, seed, oversample, session duration s, slice start: s, or the index of the
# impact to start IMPACT_LEAD_S before, rows). Brief impacts rarely drive the *filtered*
# accelerometer output to its range (the chip clips before its 50 Hz output filter); the second
# impact of wall seed 6 does, for 10 samples.
CASES = {
    'fast': ('fast', 3, 4, 1.2, 0.55, 500),
    'wall': ('wall', 6, 4, 3.4, ('impact', 1), 500),
    'fast_n16': ('fast', 4, 16, 1.0, 0.6, 200),
}
IMPACT_LEAD_S = 0.1


def case_table(scenario, seed, oversample, duration_s, start, rows):
    """Rows of one case: adc sums and decoded SI columns, plus its impact time if any."""
    columns = simulate.simulate(scenario, duration_s, seed, oversample=oversample)
    if isinstance(start, tuple):
        impacts = simulate.session_trajectory(scenario, duration_s, seed).impacts
        if len(impacts) <= start[1]:
            raise RuntimeError(f'{scenario} seed {seed}: no impact {start[1]} within '
                               f'{duration_s} s')
        start = impacts[start[1]].t_hit - IMPACT_LEAD_S
    first = int(round(start * simulate.OUTPUT_RATE_HZ))
    if first < 0 or first + rows > len(columns['t']):
        raise RuntimeError(f'{scenario} seed {seed}: slice outside the session')
    picked = slice(first, first + rows)
    adc = {name: np.asarray(columns[name][picked], dtype=np.int64)
           for name in simulate.ADC_COLUMNS}
    decoded = simulate.decode(adc, oversample)
    for name in SI_COLUMNS:
        # The session's SI columns are this decode; a mismatch means the slice is wrong.
        if not np.array_equal(decoded[name], columns[name][picked]):
            raise RuntimeError(f'{name}: decode differs from the session column')
    return columns['t'][picked], adc, decoded


def write(path, cases):
    header = ['case', 'oversample', 't'] + simulate.ADC_COLUMNS + SI_COLUMNS
    lines = [
        '# armpose.frontend_golden: adc_* are sums of `oversample` 12-bit conversions; the SI',
        '# columns are armpose.simulate.decode of them (float64). case: ' +
        ' '.join(f'{i}={name}' for i, name in enumerate(cases)),
        ','.join(header),
    ]
    for index, (name, (t, adc, decoded, oversample)) in enumerate(cases.items()):
        for row in range(len(t)):
            fields = [str(index), str(oversample), f'{t[row]:.6f}']
            fields += [str(int(adc[c][row])) for c in simulate.ADC_COLUMNS]
            fields += [f'{decoded[c][row]:.9g}' for c in SI_COLUMNS]
            lines.append(','.join(fields))
    pathlib.Path(path).write_text('\n'.join(lines) + '\n')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--output', default='tests/golden/frontend.csv')
    args = parser.parse_args(argv)
    cases = {}
    for name, (scenario, seed, oversample, duration, start, rows) in CASES.items():
        t, adc, decoded = case_table(scenario, seed, oversample, duration, start, rows)
        cases[name] = (t, adc, decoded, oversample)
        print(f'{name}: {scenario} seed {seed}, N={oversample}, t {t[0]:.3f}-{t[-1]:.3f} s')
    write(args.output, cases)
    print(f'{args.output}: {sum(len(c[0]) for c in cases.values())} rows')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
