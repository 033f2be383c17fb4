"""The estimator core drops into another firmware: every core source (firmware/*.c, and
firmware/fixed/*.c for the fixed-point build) compiles with firmware/include as its only
include path, behind a folder of decoy headers that carry the core's header names and stop
the compiler if anything reaches them. So the core includes nothing but the C library and
its own "armpose/..." headers, and a host firmware's quaternion.h or ekf.h cannot be picked
up in their place; the headers name their siblings by the folder too. And the check can
fail: a source that includes a bare core name meets the decoy."""
import os
import pathlib
import re
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
INCLUDE = ROOT / 'firmware' / 'include'
CC = os.environ.get('CC', 'cc')
FLOAT_SOURCES = sorted((ROOT / 'firmware').glob('*.c'))
FIXED_SOURCES = sorted((ROOT / 'firmware' / 'fixed').glob('*.c'))
needs_cc = pytest.mark.skipif(shutil.which(CC) is None, reason=f'no C compiler ({CC})')


@pytest.fixture(scope='module')
def decoys(tmp_path_factory):
    folder = tmp_path_factory.mktemp('decoys')
    names = [h.name for h in INCLUDE.rglob('*.h')]
    assert 'quaternion.h' in names and 'fixed_point.h' in names
    for name in names:
        (folder / name).write_text(f'#error "{name}: reached the host\'s header, not the core\'s"\n')
    return folder


def compile_only(source, decoys, fixed):
    defines = ['-DARMPOSE_ARITH_FIXED'] if fixed else []
    return subprocess.run([CC, '-std=c99', '-fsyntax-only', '-Wall', '-Werror', *defines,
                           f'-I{decoys}', f'-I{INCLUDE}', str(source)],
                          capture_output=True, text=True)


def test_the_core_is_where_the_drop_in_takes_it():
    assert len(FLOAT_SOURCES) >= 10 and len(FIXED_SOURCES) >= 8
    assert not list((ROOT / 'firmware').glob('*.h'))
    assert not list((ROOT / 'firmware' / 'fixed').glob('*.h'))


@needs_cc
@pytest.mark.parametrize('source', FLOAT_SOURCES + FIXED_SOURCES,
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_a_core_source_needs_only_its_own_headers(source, decoys):
    fixed = source.parent.name == 'fixed'
    result = compile_only(source, decoys, fixed)
    assert result.returncode == 0, result.stderr


def test_the_headers_include_their_siblings_by_the_folder():
    # A bare "quaternion.h" in a core header would be found beside it before any include
    # path, so the compile above cannot see it: the text must name the folder.
    include = re.compile(r'^\s*#\s*include\s*"([^"]+)"', re.M)
    bare = [f'{header.relative_to(ROOT)}: {name}' for header in sorted(INCLUDE.rglob('*.h'))
            for name in include.findall(header.read_text()) if not name.startswith('armpose/')]
    assert not bare


@needs_cc
def test_a_bare_core_name_meets_the_decoy(tmp_path, decoys):
    source = tmp_path / 'bare.c'
    source.write_text('#include "quaternion.h"\n')
    result = compile_only(source, decoys, False)
    assert result.returncode != 0
    assert "reached the host's header" in result.stderr
