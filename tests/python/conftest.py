import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope='session')
def armpose_sim():
    """The sanitized host replay binary (built by `make test`)."""
    path = pathlib.Path(os.environ.get('ARMPOSE_SIM', ROOT / 'build/host-san/armpose-sim'))
    if not path.exists():
        subprocess.run(['make', '-C', str(ROOT), str(path.relative_to(ROOT))], check=True)
    return path


def reference_scripts(tmp_path, commit, names):
    """The armpose modules `names` as they were at `commit`, in tmp_path/old/armpose; the
    folder to put on PYTHONPATH. Skips when the clone has no such history."""
    old = tmp_path / 'old' / 'armpose'
    old.mkdir(parents=True)
    for name in ('__init__', *names):
        shown = subprocess.run(['git', '-C', str(ROOT), 'show',
                                f'{commit}:scripts/armpose/{name}.py'], capture_output=True)
        if shown.returncode != 0:
            pytest.skip(f'reference commit not available: {shown.stderr.decode().strip()}')
        (old / f'{name}.py').write_bytes(shown.stdout)
    return old.parent
