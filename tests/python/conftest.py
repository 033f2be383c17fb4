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
