"""The committed fuzz corpus (tests/fuzz/corpus/<target>/) replayed by the gcc builds of the
fuzz targets with the host ASan/UBSan (build/host-san/fuzz-*-replay, built by `make test`).

Every seed and every kept find must still pass the targets' invariants: a firmware change
that breaks one fails here without clang or a fuzzing run. A sanitizer report fails the
test even if the exit status were to say otherwise."""
import os
import pathlib
import re
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
CORPUS = ROOT / 'tests/fuzz/corpus'
TARGETS = {
    'can_receiver': 'build/host-san/fuzz-can-receiver-replay',
    'app_loop': 'build/host-san/fuzz-app-loop-replay',
}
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


def test_replay_of_nothing_fails(tmp_path):
    """A missing input or an empty directory is no pass: the corpus test above relies on it."""
    binary = replay_binary('can_receiver')
    for argument in (tmp_path / 'missing', tmp_path):
        run = subprocess.run([str(binary), str(argument)], capture_output=True, text=True,
                             timeout=60)
        assert run.returncode == 2, run.stdout + run.stderr
