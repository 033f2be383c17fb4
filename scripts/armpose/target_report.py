"""Memory figures of a Cortex-M4F image: flash, static RAM, reserved stack, and the worst
static stack depth below a root function.

The stack depth combines GCC's -fstack-usage files (one `.su` per object: the frame of
every function compiled here) with the call graph of the linked image, read from
`arm-none-eabi-objdump -d`: `bl` calls and tail calls (`b`/`b.w` to the start of another
function). Library functions (libm, libgcc, libc) have no `.su`: their frame is estimated from
the disassembly as the sum of every push, vpush and `sub sp` in the function, which can only
overestimate. An indirect call (`blx rN`) or recursion below the root makes the figure a
lower bound, and the report says so.

Standard library only: `make firmware-emu` runs it without the .venv.
"""
import argparse
import pathlib
import re
import subprocess
import sys

FLASH = (0x08000000, 0x08100000)
SRAM = (0x20000000, 0x20020000)

FUNCTION_RE = re.compile(r'^([0-9a-f]+) <([^>]+)>:$')
INSN_RE = re.compile(r'^\s*([0-9a-f]+):\s+(\S+)\s*(.*)$')
TARGET_RE = re.compile(r'^[0-9a-f]+ <([^>+]+)>')
REGLIST_RE = re.compile(r'\{([^}]*)\}')


def section_sizes(elf, size_tool):
    """name -> (size, address) from `size -A`."""
    out = subprocess.run([size_tool, '-A', str(elf)], check=True, capture_output=True,
                         text=True).stdout
    sections = {}
    for line in out.splitlines():
        fields = line.split()
        if len(fields) == 3 and fields[1].isdigit() and fields[2].isdigit():
            sections[fields[0]] = (int(fields[1]), int(fields[2]))
    return sections


def memory(sections):
    def inside(address, region):
        return region[0] <= address < region[1]
    flash = sum(size for name, (size, address) in sections.items() if inside(address, FLASH))
    data = sections.get('.data', (0, 0))[0]
    bss = sections.get('.bss', (0, 0))[0]
    stack = sections.get('.stack', (0, 0))[0]
    return {'flash': flash + data, 'static_ram': data + bss, 'stack': stack}


def map_breakdown(map_path):
    """Flash bytes per origin (firmware/ as written, the codec generated from the DBC, hal/,
    libm, libc, libgcc, other) from the map."""
    origins = {}
    text = pathlib.Path(map_path).read_text()
    start = text.find('Linker script and memory map')
    pending = None
    for line in text[start:].splitlines():
        match = re.match(r'^ (\.\S+)\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S+)', line)
        if match is None and pending is not None:
            match = re.match(r'^\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S+)', line)
            if match:
                match = (pending, match.group(1), match.group(2), match.group(3))
            pending = None
        elif match is not None:
            match = match.groups()
        else:
            only_name = re.match(r'^ (\.\S+)$', line)
            pending = only_name.group(1) if only_name else None
            continue
        name, address, size, origin = match
        address, size = int(address, 16), int(size, 16)
        if not (FLASH[0] <= address < FLASH[1]) or size == 0 or name.startswith('.debug'):
            continue
        if 'libm' in origin:
            key = 'libm'
        elif 'libgcc' in origin:
            key = 'libgcc'
        elif 'libc' in origin:
            key = 'libc'
        elif '/generated/' in origin:
            key = 'generated'
        elif '/firmware/' in origin:
            key = 'firmware'
        elif '/hal/' in origin:
            key = 'hal'
        else:
            key = 'other'
        origins[key] = origins.get(key, 0) + size
    return origins


def read_stack_usage(su_dir):
    """function -> (bytes, qualifier) over every .su file below su_dir."""
    frames = {}
    for path in pathlib.Path(su_dir).rglob('*.su'):
        for line in path.read_text().splitlines():
            fields = line.split('\t')
            if len(fields) != 3:
                continue
            name = fields[0].rsplit(':', 1)[-1]
            size = int(fields[1])
            if name not in frames or frames[name][0] < size:
                frames[name] = (size, fields[2])
    return frames


def read_call_graph(elf, objdump):
    """function -> {'calls': set, 'indirect': bool, 'estimate': bytes} from the image."""
    out = subprocess.run([objdump, '-d', '--no-show-raw-insn', str(elf)], check=True,
                         capture_output=True, text=True).stdout
    graph = {}
    current = None
    for line in out.splitlines():
        header = FUNCTION_RE.match(line)
        if header:
            current = graph.setdefault(header.group(2),
                                       {'calls': set(), 'indirect': False, 'estimate': 0})
            current['name'] = header.group(2)
            continue
        insn = INSN_RE.match(line)
        if current is None or insn is None:
            continue
        mnemonic, operands = insn.group(2), insn.group(3)
        base = mnemonic.split('.')[0]
        if base in ('bl', 'b') or mnemonic in ('b.w', 'b.n'):
            target = TARGET_RE.match(operands)
            if target and target.group(1) != current['name']:
                # A branch to the start of another function: a call or a tail call.
                if base == 'bl' or '+' not in operands.split('<', 1)[1]:
                    current['calls'].add(target.group(1))
        elif base == 'blx':
            current['indirect'] = True
        elif base in ('push', 'stmdb') and ('sp!' in operands or base == 'push'):
            registers = REGLIST_RE.search(operands)
            if registers:
                current['estimate'] += 4 * count_registers(registers.group(1))
        elif base == 'vpush':
            registers = REGLIST_RE.search(operands)
            if registers:
                width = 8 if 'd' in registers.group(1) else 4
                current['estimate'] += width * count_registers(registers.group(1))
        elif base in ('sub', 'subw') and operands.startswith('sp,'):
            immediate = re.search(r'#(\d+)', operands)
            if immediate:
                current['estimate'] += int(immediate.group(1))
    return graph


def count_registers(text):
    count = 0
    for part in text.split(','):
        part = part.strip()
        if '-' in part:
            low, high = part.split('-')
            count += int(high[1:]) - int(low[1:]) + 1
        elif part:
            count += 1
    return count


def worst_path(root, graph, frames):
    """(bytes, path, caveats) of the deepest call chain from root."""
    caveats = set()
    memo = {}

    def frame(name):
        if name in frames:
            size, qualifier = frames[name]
            if qualifier != 'static':
                caveats.add(f'{name} has a {qualifier} frame')
            return size
        node = graph.get(name)
        if node is None:
            caveats.add(f'{name} not found')
            return 0
        return node['estimate']

    def visit(name, active):
        if name in memo:
            return memo[name]
        if name in active:
            caveats.add(f'recursion through {name}')
            return 0, []
        node = graph.get(name, {'calls': set(), 'indirect': False})
        if node['indirect']:
            caveats.add(f'indirect call in {name}')
        best = (0, [])
        for callee in sorted(node['calls']):
            depth, path = visit(callee, active | {name})
            if depth > best[0]:
                best = (depth, path)
        result = (frame(name) + best[0], [name] + best[1])
        memo[name] = result
        return result

    depth, path = visit(root, frozenset())
    return depth, path, sorted(caveats)


def report(elf, su_dir, objdump, size_tool, roots):
    lines = []
    sections = section_sizes(elf, size_tool)
    figures = memory(sections)
    lines.append(f"m4f_flash_bytes: {figures['flash']} bytes (vectors, code, constants, "
                 ".data image)")
    map_path = pathlib.Path(elf).with_suffix('.map')
    if map_path.exists():
        parts = map_breakdown(map_path)
        detail = ', '.join(f'{key} {parts[key]}' for key in
                           ('firmware', 'generated', 'hal', 'libm', 'libgcc', 'libc', 'other')
                           if key in parts)
        lines.append(f'm4f_flash_breakdown: {detail} (bytes)')
    lines.append(f"m4f_static_ram_bytes: {figures['static_ram']} bytes (.data + .bss, "
                 "stack not included)")
    lines.append(f"m4f_stack_reserved_bytes: {figures['stack']} bytes")
    frames = read_stack_usage(su_dir)
    graph = read_call_graph(elf, objdump)
    for root in roots:
        depth, path, caveats = worst_path(root, graph, frames)
        chain = ' > '.join(f"{name} {frames[name][0] if name in frames else '~' + str(graph.get(name, {}).get('estimate', 0))}"
                           for name in path)
        note = f'; {"; ".join(caveats)}' if caveats else ''
        lines.append(f'm4f_stack_static_{root}_bytes: {depth} bytes (-fstack-usage over the '
                     f'call graph: {chain}{note})')
    return lines


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--elf', required=True)
    parser.add_argument('--su-dir', required=True)
    parser.add_argument('--objdump', default='arm-none-eabi-objdump')
    parser.add_argument('--size', default='arm-none-eabi-size')
    parser.add_argument('--root', action='append', default=None,
                        help='function whose worst stack to report (repeatable)')
    args = parser.parse_args()
    for line in report(args.elf, args.su_dir, args.objdump, args.size,
                       args.root or ['estimator_update']):
        print(line)
    return 0


if __name__ == '__main__':
    sys.exit(main())
