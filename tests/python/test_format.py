"""The tree keeps its conventions (.clang-format, .editorconfig): clang-format would change no
C file, and every C line is within 100 columns, without tabs or trailing blanks, the file
ending in a newline. The generated CAN codec is cantools' text and is left as it comes
(firmware/can/generated/.clang-format turns formatting off)."""
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
CLANG_FORMAT = shutil.which('clang-format')
needs_clang_format = pytest.mark.skipif(
    CLANG_FORMAT is None,
    reason='clang-format not installed (scripts/apt-packages.txt; make deps installs it)')


def c_files():
    listed = subprocess.run(['git', 'ls-files', '*.c', '*.h'], cwd=ROOT, capture_output=True,
                            text=True, check=True).stdout.split()
    return [ROOT / name for name in listed if not name.startswith('firmware/can/generated/')]


@needs_clang_format
def test_clang_format_would_change_nothing():
    files = [str(path) for path in c_files()]
    assert len(files) > 100
    result = subprocess.run([CLANG_FORMAT, '--dry-run', '--Werror', *files], cwd=ROOT,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[:4000]


@needs_clang_format
def test_a_misformatted_file_is_refused(tmp_path):
    source = tmp_path / 'misformatted.c'
    source.write_text('int  f( int x ){return x;}\n')
    result = subprocess.run([CLANG_FORMAT, f'--style=file:{ROOT / ".clang-format"}',
                             '--dry-run', '--Werror', str(source)],
                            capture_output=True, text=True)
    assert result.returncode != 0


def test_c_lines_keep_the_editorconfig():
    problems = []
    for path in c_files():
        text = path.read_text()
        if text and not text.endswith('\n'):
            problems.append(f'{path.relative_to(ROOT)}: no final newline')
        for number, line in enumerate(text.split('\n'), 1):
            where = f'{path.relative_to(ROOT)}:{number}'
            if len(line) > 100:
                problems.append(f'{where}: {len(line)} columns')
            if '\t' in line:
                problems.append(f'{where}: a tab')
            if line != line.rstrip():
                problems.append(f'{where}: trailing blanks')
    assert not problems, '\n'.join(problems[:40])
