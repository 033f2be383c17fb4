"""Running the emulated images under QEMU: the Cortex-M4F ones (build/target-emu/) on the
netduinoplus2, the Cortex-M3 ones (build/target-m3-*/) on the mps2-an385.

QEMU's netduinoplus2 is an STM32F405. `-icount shift=0` makes every instruction advance the
virtual clock by 1 ns, which the image's instruction counter relies on; the program's
arguments travel through `-semihosting-config arg=...` and its files are the host's, relative
to `cwd`. The wall-clock timeout means a hung emulator fails the caller instead of hanging it.
"""
import os
import shutil
import subprocess
import sys

QEMU = os.environ.get('QEMU_ARM', 'qemu-system-arm')
TOOLS = ('arm-none-eabi-gcc', QEMU)


def missing_tools():
    """The cross tools that are not on PATH."""
    return [tool for tool in TOOLS if shutil.which(tool) is None]


def missing_tools_message():
    """What to install, or None when every cross tool is there."""
    missing = missing_tools()
    if not missing:
        return None
    return (f'missing {", ".join(missing)}: install gcc-arm-none-eabi, libnewlib-arm-none-eabi '
            'and qemu-system-arm (make deps does, as root)')


def command(elf, args, machine='netduinoplus2'):
    for arg in args:
        if ',' in arg or ' ' in arg:
            raise ValueError(f'semihosting argument {arg!r}: no commas or spaces')
    semihosting = ','.join(['enable=on', 'target=native', 'arg=armpose-emu']
                           + [f'arg={arg}' for arg in args])
    return [QEMU, '-M', machine, '-nographic', '-monitor', 'none', '-serial', 'null',
            '-icount', 'shift=0', '-semihosting-config', semihosting, '-kernel', str(elf)]


def run(elf, args, cwd, timeout=120, machine='netduinoplus2'):
    """CompletedProcess of one emulated run (text output, not checked). machine is
    'netduinoplus2' (the STM32F405 images) or 'mps2-an385' (the Cortex-M3 ones)."""
    return subprocess.run(command(elf, args, machine), cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


def bench_lines(elf, args, cwd, prefix, timeout, machine='netduinoplus2'):
    """The `prefix...: value unit` lines of one emulated benchmark run; a failed run ends the
    program with its stderr."""
    result = run(elf, args, cwd=cwd, timeout=timeout, machine=machine)
    if result.returncode != 0:
        sys.stderr.write(result.stderr)
        raise SystemExit(f'{elf}: exit status {result.returncode}')
    return [line for line in result.stdout.splitlines() if line.startswith(prefix)]


def figures(stdout):
    """`name: value ...` lines -> {name: int value} (lines without an integer are skipped)."""
    values = {}
    for line in stdout.splitlines():
        name, _, rest = line.partition(': ')
        fields = rest.split()
        if fields and fields[0].isdigit():
            values[name] = int(fields[0])
    return values
