"""Sessions that once drove the estimator to non-finite or silently wrong output, replayed
through armpose-sim: every output value finite, the bad row rejected with the estimator's
state said, the rows around it tracked as usual."""
import csv
import io
import math
import subprocess

import pytest

from conftest import ROOT

DATA = ROOT / 'tests/data/reliability'
INITIALISING, TRACKING, INPUT_REJECTED = 1 << 0, 1 << 1, 1 << 6


def replay(armpose_sim, session, *options):
    run = subprocess.run([str(armpose_sim), '--input', str(session), '--output', '-', *options],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    assert 'non-finite' not in run.stderr
    rows = list(csv.DictReader(io.StringIO(run.stdout)))
    for row in rows:
        for name, value in row.items():
            assert math.isfinite(float(value)), (name, row)
    return rows, run.stderr


def flags(rows):
    return [int(row['flags']) for row in rows]


@pytest.mark.parametrize('options', [(), ('--sensor-filter-hz', '1,1')])
def test_samples_a_tenth_of_a_nanosecond_apart(armpose_sim, options):
    rows, stderr = replay(armpose_sim, DATA / 'tiny-dt-session.csv', *options)
    # The third row is 1e-10 s after the second: below the shortest interval accepted.
    assert flags(rows)[2] == INITIALISING | INPUT_REJECTED
    assert [row['qs0'] for row in rows[1:3]] == [rows[1]['qs0']] * 2
    assert flags(rows)[3] & INPUT_REJECTED == 0
    assert '1 rejected' in stderr
    for row in rows:
        norm = math.sqrt(sum(float(row[f'qs{i}']) ** 2 for i in range(4)))
        assert abs(norm - 1.0) < 1e-6


def test_wrist_a_billion_kilometres_away(armpose_sim):
    rows, stderr = replay(armpose_sim, DATA / 'huge-wrist-session.csv')
    # Rejected before the first fit: the estimator says it is initialising.
    assert flags(rows)[0] == INITIALISING | INPUT_REJECTED
    assert all(f & INPUT_REJECTED == 0 for f in flags(rows)[1:])
    assert '1 rejected' in stderr


def test_vanishing_filter_corner_is_refused(armpose_sim):
    run = subprocess.run([str(armpose_sim), '--input', str(DATA / 'tiny-dt-session.csv'),
                          '--output', '-', '--sensor-filter-hz', '1e-30,1e-30'],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode != 0
    assert run.stdout == ''
    assert 'accel_filter_hz' in run.stderr and '[1, 10000] Hz' in run.stderr
