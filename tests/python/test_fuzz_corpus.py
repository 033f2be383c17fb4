"""The committed fuzz corpus (tests/fuzz/corpus/<target>/) and the minimised crashes
(tests/fuzz/crashes/<target>/) replayed by the gcc builds of the fuzz targets with the host
ASan/UBSan (build/host-san/fuzz-*-replay, built by `make test`).

Every seed and every kept find must still pass the targets' invariants: a firmware change
that breaks one fails here without clang or a fuzzing run. Each crash is a test of its own,
named after its file, and passes once the defect its note describes is fixed. A sanitizer
report fails the test even if the exit status were to say otherwise."""
import os
import pathlib
import re
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
CORPUS = ROOT / 'tests/fuzz/corpus'
CRASHES = ROOT / 'tests/fuzz/crashes'
CRASH_NOTES = CRASHES / 'README.md'
TARGETS = {t: f'build/host-san/fuzz-{t.replace("_", "-")}-replay' for t in (
    'can_receiver', 'app_loop', 'session_reader', 'candump_log', 'estimator_float',
    'estimator_fixed', 'calibration_file')}
# The estimator targets decode the same bytes into the same samples: a crash found on one
# arithmetic replays on the other as well.
REPLAYED_BY = {'estimator_float': ('estimator_float', 'estimator_fixed'),
               'estimator_fixed': ('estimator_fixed', 'estimator_float')}
SANITIZER_OUTPUT = re.compile(
    r'AddressSanitizer|LeakSanitizer|UndefinedBehaviorSanitizer|runtime error:|'
    r'invariant failed|SUMMARY:')


def replay_binary(target):
    env = f'FUZZ_{target.upper()}_REPLAY'
    path = pathlib.Path(os.environ.get(env, ROOT / TARGETS[target]))
    if not path.exists():  # run alone, not from `make test`
        subprocess.run(['make', '--no-print-directory', '-C', str(ROOT),
                        str(path.relative_to(ROOT))], check=True, capture_output=True)
    return path


@pytest.mark.parametrize('target', sorted(TARGETS))
def test_corpus_replays_clean(target):
    inputs = sorted(p for p in (CORPUS / target).iterdir() if p.is_file())
    assert inputs, f'no corpus in {CORPUS / target}'
    binary = replay_binary(target)
    env = dict(os.environ, UBSAN_OPTIONS='print_stacktrace=1', ASAN_OPTIONS='detect_leaks=1')
    run = subprocess.run([str(binary), str(CORPUS / target)], capture_output=True, text=True,
                         timeout=600, env=env)
    output = run.stdout + run.stderr
    assert run.returncode == 0, f'{binary.name} exit {run.returncode}:\n{output[-4000:]}'
    assert not SANITIZER_OUTPUT.search(output), output[-4000:]
    # The driver counts what it ran: all of it, not an empty directory.
    assert f'{len(inputs)} inputs passed' in run.stdout


def crash_files():
    if not CRASHES.is_dir():
        return []
    return sorted(f for d in CRASHES.iterdir() if d.is_dir() for f in d.iterdir()
                  if f.is_file())


def crash_cases():
    return [pytest.param(target, f, id=f'{target}:{f.parent.name}/{f.name}')
            for f in crash_files() for target in REPLAYED_BY.get(f.parent.name, (f.parent.name,))]


@pytest.mark.parametrize('target,crash', crash_cases())
def test_crash_replays_clean(target, crash):
    binary = replay_binary(target)
    env = dict(os.environ, UBSAN_OPTIONS='print_stacktrace=1', ASAN_OPTIONS='detect_leaks=1')
    run = subprocess.run([str(binary), str(crash)], capture_output=True, text=True,
                         timeout=120, env=env)
    output = run.stdout + run.stderr
    assert run.returncode == 0 and not SANITIZER_OUTPUT.search(output), \
        f'{crash.relative_to(ROOT)} on {binary.name} (see {CRASH_NOTES.name}):\n{output[-4000:]}'
    assert '1 inputs passed' in run.stdout


def test_every_crash_has_a_note():
    """A crash file without its note is a regression test nobody can read."""
    notes = CRASH_NOTES.read_text() if CRASH_NOTES.exists() else ''
    missing = [str(f.relative_to(CRASHES)) for f in crash_files()
               if f'{f.parent.name}/{f.name}' not in notes]
    assert not missing, f'not described in {CRASH_NOTES.relative_to(ROOT)}: {missing}'


def test_replay_of_nothing_fails(tmp_path):
    """A missing input or an empty directory is no pass: the corpus test above relies on it."""
    binary = replay_binary('can_receiver')
    for argument in (tmp_path / 'missing', tmp_path):
        run = subprocess.run([str(binary), str(argument)], capture_output=True, text=True,
                             timeout=60)
        assert run.returncode == 2, run.stdout + run.stderr
