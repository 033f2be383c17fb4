"""Every result armpose/check_result.h marks (HAL status, *_init, settings_store_save, the
decoders) is used or deliberately cast to void: `make check-results` compiles the host code,
the tests and the STM32F4 drivers with clang, the dropped result an error. And the check can
fail: a call that drops estimator_init's result is refused, the same call cast to void is
not."""
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
CLANG = shutil.which('clang')
needs_clang = pytest.mark.skipif(
    CLANG is None, reason='clang not installed (scripts/apt-packages.txt; make deps installs it)')

DROPPING = '''#include "armpose/estimator.h"
void start(estimator_t *estimator, const estimator_config_t *config);
void start(estimator_t *estimator, const estimator_config_t *config)
{
    CALL;
}
'''


@needs_clang
def test_the_tree_uses_every_marked_result():
    result = subprocess.run(['make', '--no-print-directory', '-s', 'check-results'], cwd=ROOT,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


@needs_clang
@pytest.mark.parametrize('call, refused', [('estimator_init(estimator, config)', True),
                                           ('(void)estimator_init(estimator, config)', False)])
def test_a_dropped_result_is_refused(tmp_path, call, refused):
    source = tmp_path / 'caller.c'
    source.write_text(DROPPING.replace('CALL', call))
    includes = [f'-I{ROOT / d}' for d in ('firmware/include', 'hal')]
    result = subprocess.run([CLANG, '-std=c99', '-fsyntax-only', '-Wno-everything',
                             '-Werror=unused-result', *includes, str(source)],
                            capture_output=True, text=True)
    assert (result.returncode != 0) == refused, result.stderr
    if refused:
        assert 'warn_unused_result' in result.stderr
