#!/usr/bin/env python3
"""Runs a shell script where a SocketCAN vcan0 interface exists: inside a throw-away QEMU VM
(Debian's own kernel, TCG) on a machine whose kernel has no CAN, or directly on the host when
its kernel has vcan. Usage and the exit statuses: see tests/vcan/run-in-vm.sh.

VM mode. The kernel is the installed linux-image-amd64's /boot/vmlinuz-RELEASE, booted as
the ELF vmlinux it contains (extracted once into build/vcan/) through QEMU's PVH entry: that
skips the kernel's xz self-decompression, which takes longer than the rest of the boot under
TCG (the bzImage itself boots when the extraction is not possible). The initramfs has
busybox-static with every applet, the modules (decompressed) for CAN, vcan and the virtio
output disk from /lib/modules/RELEASE, resolved through modules.dep, and can-utils with the
shared libraries and loader ldd lists. That part is cached in
build/vcan/initramfs-KEY.cpio.gz, KEY hashing every input (this file, init.sh, each file's
path, size and mtime), so it is rebuilt when any of them changes. Each run appends a second,
uncompressed cpio archive with the script, the --put files (the kernel unpacks concatenated
archives in order) and /vcan/config. Files come back through a sparse raw disk image
(virtio-blk, /dev/vda in the guest) onto which init.sh writes a tar of the results; the
script's exit status is one of its members. Only the standard library is used.
"""
import argparse
import gzip
import hashlib
import io
import lzma
import os
import pathlib
import re
import shlex
import shutil
import signal
import socket
import stat
import subprocess
import sys
import tarfile
import tempfile
import threading
import time
import zlib

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]
CACHE = pathlib.Path(os.environ.get('VCAN_CACHE', ROOT / 'build' / 'vcan'))
INIT = HERE / 'init.sh'

# The modules every VM loads (with their dependencies): the virtio PCI transport and block
# driver of the output disk first (so that a later failure can still be reported through
# it), then SocketCAN, raw sockets and the virtual CAN driver.
BASE_MODULES = ('virtio_pci', 'virtio_blk', 'can', 'can-raw', 'can-dev', 'vcan')
CAN_UTILS = ('candump', 'canplayer', 'cansend', 'cangen')
GUEST_WORK = '/work'

EXIT_TIMEOUT = 124
EXIT_HARNESS = 125
# The guest kills the script this many seconds before --timeout (kernel uptime), which
# leaves time to collect and write the results; the host kills QEMU GRACE_S after --timeout.
GUEST_MARGIN_S = 2
GRACE_S = 3
CONSOLE_TAIL = 40
ARPHRD_CAN = 280


class HarnessError(Exception):
    """A failure of the harness or the VM, not of the guest script: exit status 125."""


def log(msg):
    print(f'run-in-vm: {msg}', file=sys.stderr, flush=True)


# --- ELF and shared libraries -------------------------------------------------------------

def elf_interpreter(path):
    """The PT_INTERP of a 64-bit little-endian ELF file, '' if static, None if not ELF."""
    try:
        with open(path, 'rb') as f:
            head = f.read(64)
            if len(head) < 64 or head[:4] != b'\x7fELF' or head[4] != 2 or head[5] != 1:
                return None
            phoff = int.from_bytes(head[32:40], 'little')
            phentsize = int.from_bytes(head[54:56], 'little')
            phnum = int.from_bytes(head[56:58], 'little')
            f.seek(phoff)
            table = f.read(phentsize * phnum)
    except OSError:
        return None
    for i in range(phnum):
        entry = table[i * phentsize:(i + 1) * phentsize]
        if int.from_bytes(entry[0:4], 'little') == 3:  # PT_INTERP
            offset = int.from_bytes(entry[8:16], 'little')
            size = int.from_bytes(entry[32:40], 'little')
            with open(path, 'rb') as f:
                f.seek(offset)
                return f.read(size).rstrip(b'\0').decode()
    return ''


def shared_libraries(path):
    """The absolute paths (as the loader looks them up) of a dynamic executable's shared
    libraries and of its loader, from ldd."""
    try:
        out = subprocess.run(['ldd', str(path)], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError) as e:
        raise HarnessError(f'ldd {path} failed: {e}') from e
    libs = []
    for line in out.splitlines():
        line = line.strip()
        if 'not found' in line:
            raise HarnessError(f'{path}: shared library {line.split()[0]} not found')
        m = re.match(r'(?:\S+ => )?(/\S+) \(0x[0-9a-f]+\)$', line)
        if m:
            libs.append(m.group(1))
    return libs


# --- cpio (newc) ----------------------------------------------------------------------------

class Cpio:
    """A newc cpio archive in memory; every entry belongs to root, missing parent directories
    are added (the kernel's unpacker does not create them)."""

    def __init__(self):
        self.buf = io.BytesIO()
        self.ino = 1
        self.dirs = {''}

    def _entry(self, name, mode, data=b'', mtime=0, rdev=(0, 0)):
        name = name.strip('/')
        self._parents(name)
        fields = (self.ino, mode, 0, 0, 1, int(mtime), len(data), 0, 0, rdev[0], rdev[1],
                  len(name.encode()) + 1, 0)
        self.ino += 1
        self.buf.write(b'070701' + b''.join(b'%08X' % v for v in fields))
        self.buf.write(name.encode() + b'\0')
        self._pad()
        self.buf.write(data)
        self._pad()

    def _pad(self):
        self.buf.write(b'\0' * (-self.buf.tell() % 4))

    def _parents(self, name):
        parent = name.rpartition('/')[0]
        if parent not in self.dirs:
            self.directory(parent)

    def directory(self, name, mode=0o755):
        name = name.strip('/')
        if name in self.dirs:
            return
        self._entry(name, stat.S_IFDIR | mode)
        self.dirs.add(name)

    def file(self, name, data, mode=0o644, mtime=0):
        self._entry(name, stat.S_IFREG | (mode & 0o7777), data, mtime)

    def symlink(self, name, target):
        self._entry(name, stat.S_IFLNK | 0o777, target.encode())

    def chardev(self, name, major, minor, mode=0o600):
        self._entry(name, stat.S_IFCHR | mode, rdev=(major, minor))

    def tree(self, name, local):
        """A local file, symlink or directory (recursively) at name."""
        st = os.lstat(local)
        if stat.S_ISLNK(st.st_mode):
            self.symlink(name, os.readlink(local))
        elif stat.S_ISDIR(st.st_mode):
            self.directory(name, stat.S_IMODE(st.st_mode) | 0o700)
            for child in sorted(os.listdir(local)):
                self.tree(f'{name}/{child}', os.path.join(local, child))
        elif stat.S_ISREG(st.st_mode):
            self.file(name, pathlib.Path(local).read_bytes(), stat.S_IMODE(st.st_mode),
                      st.st_mtime)
        else:
            raise HarnessError(f'{local}: only files, directories and symlinks can be put')

    def finish(self):
        self._entry('TRAILER!!!', 0)
        return self.buf.getvalue()


# --- kernel, modules ------------------------------------------------------------------------

def find_kernel(explicit):
    """(vmlinuz path, release) of the installed linux-image-amd64 (or of --kernel)."""
    if explicit:
        path = pathlib.Path(explicit)
        release = path.name.removeprefix('vmlinuz-')
    else:
        release = None
        try:
            depends = subprocess.run(['dpkg-query', '-W', '-f=${Depends}', 'linux-image-amd64'],
                                     capture_output=True, text=True).stdout
            m = re.search(r'linux-image-(\S+)', depends)
            release = m.group(1) if m else None
        except OSError:
            pass
        if release is None:  # not a Debian machine: the newest kernel with its modules
            found = sorted((p for p in pathlib.Path('/boot').glob('vmlinuz-*')
                            if pathlib.Path(f'/lib/modules/{p.name[8:]}/modules.dep').exists()),
                           key=lambda p: [int(x) if x.isdigit() else x
                                          for x in re.split(r'(\d+)', p.name)])
            if not found:
                raise HarnessError('no kernel: install linux-image-amd64 '
                                   '(scripts/apt-packages.txt) or pass --kernel')
            release = found[-1].name[8:]
        path = pathlib.Path('/boot') / f'vmlinuz-{release}'
    if not path.is_file() or not os.access(path, os.R_OK):
        raise HarnessError(f'kernel {path} missing or unreadable (install linux-image-amd64)')
    moddir = pathlib.Path('/lib/modules') / release
    if not (moddir / 'modules.dep').is_file():
        raise HarnessError(f'{moddir}/modules.dep missing: the modules of kernel {release} '
                           'are not installed')
    return path, release


def elf_notes(data):
    """(name, type) of every note in an ELF64 image's PT_NOTE segments."""
    phoff = int.from_bytes(data[32:40], 'little')
    phentsize = int.from_bytes(data[54:56], 'little')
    notes = []
    for i in range(int.from_bytes(data[56:58], 'little')):
        ph = data[phoff + i * phentsize:phoff + (i + 1) * phentsize]
        if int.from_bytes(ph[0:4], 'little') != 4:  # PT_NOTE
            continue
        pos = int.from_bytes(ph[8:16], 'little')
        end = pos + int.from_bytes(ph[32:40], 'little')
        while pos + 12 <= end:
            namesz, descsz, ntype = (int.from_bytes(data[pos + k:pos + k + 4], 'little')
                                     for k in (0, 4, 8))
            notes.append((data[pos + 12:pos + 12 + namesz].rstrip(b'\0'), ntype))
            pos += 12 + (namesz + 3) // 4 * 4 + (descsz + 3) // 4 * 4
    return notes


def uncompressed_kernel(bzimage, release):
    """The ELF vmlinux inside bzimage, cached, if QEMU can boot it directly (it has the PVH
    entry note): that skips the kernel's own decompression, about 3.5 s of each boot under
    TCG. None when it cannot be had (then the bzImage boots, only slower)."""
    st = bzimage.stat()
    out = CACHE / f'vmlinux-{release}-{st.st_size}-{st.st_mtime_ns}'
    if out.exists():
        return out
    data = bzimage.read_bytes()
    try:
        setup_sects = data[0x1f1] or 4
        offset = (setup_sects + 1) * 512 + int.from_bytes(data[0x248:0x24c], 'little')
        payload = data[offset:offset + int.from_bytes(data[0x24c:0x250], 'little')]
        if payload.startswith(b'\xfd7zXZ\0'):
            elf = lzma.LZMADecompressor().decompress(payload)
        elif payload.startswith(b'\x1f\x8b'):
            elf = zlib.decompressobj(31).decompress(payload)
        elif payload.startswith(b'\x28\xb5\x2f\xfd') and shutil.which('zstd'):
            elf = subprocess.run(['zstd', '-dc'], input=payload, capture_output=True,
                                 check=True).stdout
        else:
            return None
        if elf[:4] != b'\x7fELF' or (b'Xen', 18) not in elf_notes(elf):  # PHYS32_ENTRY
            return None
    except (IndexError, lzma.LZMAError, zlib.error, subprocess.CalledProcessError):
        return None
    CACHE.mkdir(parents=True, exist_ok=True)
    for old in CACHE.glob('vmlinux-*'):  # another kernel's (not another run's temporary)
        if '.tmp' not in old.name:
            old.unlink(missing_ok=True)
    tmp = out.with_name(out.name + f'.tmp{os.getpid()}')
    tmp.write_bytes(elf)
    os.replace(tmp, out)
    return out


def module_name(path):
    name = os.path.basename(path)
    name = re.sub(r'\.ko(\.(xz|zst|gz))?$', '', name)
    return name.replace('-', '_')


def resolve_modules(moddir, wanted):
    """The module files (paths relative to moddir) to load for wanted, dependencies first;
    modules built into the kernel are left out."""
    deps, paths = {}, {}
    for line in (moddir / 'modules.dep').read_text().splitlines():
        if ':' not in line:
            continue
        mod, _, rest = line.partition(':')
        name = module_name(mod)
        paths[name] = mod
        deps[name] = [module_name(d) for d in rest.split()]
    builtin = set()
    if (moddir / 'modules.builtin').exists():
        builtin = {module_name(p) for p in (moddir / 'modules.builtin').read_text().split()}
    order, seen = [], set()

    def visit(name, chain):
        if name in seen:
            return
        if name not in paths:
            if name in builtin:
                seen.add(name)
                return
            raise HarnessError(f'kernel module {name} (needed by {" <- ".join(chain) or "the VM"}) '
                               f'is not in {moddir}/modules.dep')
        seen.add(name)
        for dep in deps[name]:
            visit(dep, [name] + chain)
        order.append(paths[name])

    for name in wanted:
        visit(name.replace('-', '_'), [])
    return order


def read_module(path):
    """A module's bytes, decompressed (busybox insmod does not take compressed modules)."""
    data = pathlib.Path(path).read_bytes()
    if path.endswith('.xz'):
        return lzma.decompress(data)
    if path.endswith('.gz'):
        return gzip.decompress(data)
    if path.endswith('.zst'):
        if not shutil.which('zstd'):
            raise HarnessError(f'{path} is zstd-compressed: install zstd')
        return subprocess.run(['zstd', '-dc', path], capture_output=True, check=True).stdout
    return data


def stripped_module_path(path):
    return re.sub(r'\.(xz|zst|gz)$', '', path)


# --- the cached base initramfs --------------------------------------------------------------

def find_busybox():
    for candidate in ('/bin/busybox', '/usr/bin/busybox', shutil.which('busybox')):
        if candidate and os.path.isfile(candidate):
            if elf_interpreter(candidate) == '':
                return candidate
            raise HarnessError(f'{candidate} is dynamically linked: install busybox-static')
    raise HarnessError('busybox not found: install busybox-static')


def base_inputs(release, modules):
    """Everything the base initramfs is made of: (guest path, host path) pairs, the module
    list and busybox's applets."""
    moddir = pathlib.Path('/lib/modules') / release
    busybox = find_busybox()
    applets = subprocess.run([busybox, '--list-full'], capture_output=True, text=True,
                             check=True).stdout.split()
    files = [('bin/busybox', busybox)]
    for tool in CAN_UTILS:
        path = shutil.which(tool)
        if not path:
            raise HarnessError(f'{tool} not found: install can-utils')
        files.append((f'usr/bin/{tool}', path))
        if elf_interpreter(path):
            files += [(lib, lib) for lib in shared_libraries(path)]
    mods = resolve_modules(moddir, modules)
    files += [(f'lib/modules/{release}/{stripped_module_path(m)}', str(moddir / m)) for m in mods]
    return files, [stripped_module_path(m) for m in mods], applets


def base_initramfs(release, modules):
    """The path of the gzip'ed base archive, built unless cached under the inputs' key."""
    files, mods, applets = base_inputs(release, modules)
    key = hashlib.sha256()
    for part in (pathlib.Path(__file__).read_bytes(), INIT.read_bytes(), release.encode(),
                 '\n'.join(mods).encode(), '\n'.join(applets).encode()):
        key.update(part + b'\0')
    for guest, host in files:
        st = os.stat(host)
        key.update(f'{guest}\0{host}\0{st.st_size}\0{st.st_mtime_ns}\0'.encode())
    out = CACHE / f'initramfs-{key.hexdigest()[:16]}.cpio.gz'
    if out.exists():
        os.utime(out)  # in use: not stale (see below)
        return out
    t0 = time.monotonic()
    cpio = Cpio()
    for d in ('bin', 'sbin', 'usr/bin', 'usr/sbin', 'proc', 'sys', 'dev', 'tmp', 'etc',
              'root', 'work', 'vcan'):
        cpio.directory(d, 0o1777 if d == 'tmp' else 0o755)
    cpio.chardev('dev/console', 5, 1)
    cpio.chardev('dev/null', 1, 3, 0o666)
    for guest, host in files:
        data = read_module(host) if '/lib/modules/' in host else pathlib.Path(host).read_bytes()
        cpio.file(guest, data, 0o755 if not guest.startswith('lib/modules/') else 0o644)
    for applet in applets:
        if applet != 'bin/busybox':
            cpio.symlink(applet, '/bin/busybox')
    cpio.file('init', INIT.read_bytes(), 0o755)
    cpio.file('vcan/modules.list', ''.join(m + '\n' for m in mods).encode())
    cpio.file('etc/passwd', b'root:x:0:0:root:/root:/bin/sh\n')
    cpio.file('etc/group', b'root:x:0:\n')
    data = gzip.compress(cpio.finish(), compresslevel=6, mtime=0)
    data += b'\0' * (-len(data) % 512)  # the next archive must start 4-byte aligned
    CACHE.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(f'.tmp{os.getpid()}')
    tmp.write_bytes(data)
    os.replace(tmp, out)
    manifest = [f'{g} <- {h}' for g, h in files] + [f'{a} -> /bin/busybox' for a in applets]
    out.with_suffix('').with_suffix('.txt').write_text('\n'.join(manifest) + '\n')
    for old in CACHE.glob('initramfs-*.cpio.gz'):  # inputs changed: the old ones are stale
        try:  # unless another run used one within the hour (other --module sets)
            if old != out and time.time() - old.stat().st_mtime > 3600:
                old.unlink()
                old.with_suffix('').with_suffix('.txt').unlink(missing_ok=True)
        except FileNotFoundError:
            pass
    log(f'built {out.relative_to(ROOT) if out.is_relative_to(ROOT) else out} '
        f'({len(data) // 1024} KiB, {time.monotonic() - t0:.1f} s)')
    return out


# --- arguments ------------------------------------------------------------------------------

def guest_path(path, option):
    p = pathlib.PurePosixPath(path)
    if not path or p.is_absolute() or '..' in p.parts:
        raise HarnessError(f'{option} {path!r}: guest paths are relative to the work directory '
                           f'({GUEST_WORK} in the VM) and may not contain ".."')
    return str(p)


def parse_args(argv):
    ap = argparse.ArgumentParser(prog='run-in-vm.sh', description=__doc__.split('\n\n')[0])
    ap.add_argument('--timeout', type=float, default=float(os.environ.get('VCAN_TIMEOUT', 120)),
                    help='seconds for the whole run, boot included (default 120)')
    ap.add_argument('--put', action='append', default=[], metavar='LOCAL[:GUEST]',
                    help='copy a file or directory into the work directory first')
    ap.add_argument('--get', action='append', default=[], metavar='GUEST:LOCAL',
                    help='copy a file or directory out of the work directory afterwards')
    ap.add_argument('--env', action='append', default=[], metavar='NAME=VALUE',
                    help='environment variable for the script')
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument('--vm', dest='mode', action='store_const', const='vm',
                      help='always run in the VM')
    mode.add_argument('--no-vm', dest='mode', action='store_const', const='host',
                      help='run on this machine (its kernel must have vcan; root)')
    ap.add_argument('--no-iface', action='store_true',
                    help='do not set up vcan0 (for scripts that need no CAN)')
    ap.add_argument('--module', action='append', default=[],
                    help='load another kernel module in the VM (e.g. can-bcm)')
    ap.add_argument('--kernel', help='vmlinuz to boot (default: linux-image-amd64\'s)')
    ap.add_argument('--append', default='', help='extra kernel command line arguments')
    ap.add_argument('--mem', default='512M', help='VM memory (default 512M)')
    ap.add_argument('--out-size', type=int, default=256, metavar='MIB',
                    help='size of the VM\'s output disk (default 256 MiB, sparse)')
    ap.add_argument('--console', metavar='FILE', help='save the VM console log here')
    ap.add_argument('-v', '--verbose', action='store_true', help='show the VM console live')
    ap.add_argument('script', help='the shell script to run (POSIX sh)')
    ap.add_argument('args', nargs='*', help='its arguments')
    args = ap.parse_args(argv)
    args.mode = args.mode or os.environ.get('VCAN_MODE', 'auto')
    if args.mode not in ('auto', 'vm', 'host'):
        raise HarnessError(f'VCAN_MODE={args.mode}: expected auto, vm or host')
    args.puts = []
    for spec in args.put:
        local, sep, guest = spec.partition(':')
        if not os.path.lexists(local):
            raise HarnessError(f'--put {spec}: {local} does not exist')
        args.puts.append((local, guest_path(guest if sep else os.path.basename(
            os.path.normpath(local)), '--put')))
    args.gets = []
    for spec in args.get:
        guest, sep, local = spec.partition(':')
        if not sep or not local:
            raise HarnessError(f'--get {spec}: expected GUEST_PATH:LOCAL_PATH')
        if '\n' in guest:
            raise HarnessError('--get: no newlines in paths')
        args.gets.append((guest_path(guest, '--get'), local))
    for spec in args.env:
        if not re.match(r'[A-Za-z_][A-Za-z0-9_]*=', spec):
            raise HarnessError(f'--env {spec}: expected NAME=VALUE')
    if not os.path.isfile(args.script):
        raise HarnessError(f'script {args.script} not found')
    if args.timeout <= 0:
        raise HarnessError('--timeout must be positive')
    return args


def copy_out(src, dst):
    dst = pathlib.Path(dst)
    if dst.parent:
        dst.parent.mkdir(parents=True, exist_ok=True)
    if os.path.isdir(dst) and not os.path.islink(dst):
        shutil.rmtree(dst)
    elif os.path.lexists(dst):
        os.unlink(dst)
    if os.path.isdir(src) and not os.path.islink(src):
        shutil.copytree(src, dst, symlinks=True)
    else:
        shutil.copy2(src, dst, follow_symlinks=False)


def check_outputs(rc, missing_gets):
    """The final exit status given the script's and the --get files that did not exist."""
    for guest, _ in missing_gets:
        log(f'{"error" if rc == 0 else "note"}: the script did not create {guest}')
    if rc == 0 and missing_gets:
        return EXIT_HARNESS
    return rc


# --- host mode ------------------------------------------------------------------------------

def is_vcan(iface):
    try:
        return int(pathlib.Path(f'/sys/class/net/{iface}/type').read_text()) == ARPHRD_CAN
    except (OSError, ValueError):
        return False


def host_has_vcan():
    """True if this kernel has SocketCAN and vcan0 exists or can be created."""
    if not hasattr(socket, 'AF_CAN'):
        return False
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError:
        return False
    if is_vcan('vcan0'):
        return True
    if not shutil.which('ip'):  # no iproute2: the VM has its own
        return False
    probe = f'vcanprobe{os.getpid() % 100000}'
    ok = subprocess.run(['ip', 'link', 'add', 'dev', probe, 'type', 'vcan'],
                        capture_output=True).returncode == 0
    if ok:
        subprocess.run(['ip', 'link', 'del', 'dev', probe], capture_output=True)
    return ok


def host_setup_vcan0():
    """Brings vcan0 up, creating it if needed; True if it was created (and is to be deleted)."""
    created = False
    if not is_vcan('vcan0'):
        if os.path.exists('/sys/class/net/vcan0'):
            raise HarnessError('vcan0 exists on this machine but is not a CAN interface')
        if not shutil.which('ip'):
            raise HarnessError('host mode needs ip (install iproute2)')
        if shutil.which('modprobe'):
            subprocess.run(['modprobe', '-q', 'vcan'], capture_output=True)
        r = subprocess.run(['ip', 'link', 'add', 'dev', 'vcan0', 'type', 'vcan'],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise HarnessError('ip link add dev vcan0 type vcan failed (root or CAP_NET_ADMIN '
                               f'needed): {r.stderr.strip()}')
        created = True
    r = subprocess.run(['ip', 'link', 'set', 'up', 'vcan0'], capture_output=True, text=True)
    if r.returncode != 0:
        raise HarnessError(f'ip link set up vcan0 failed: {r.stderr.strip()}')
    return created


def run_host(args):
    for tool in CAN_UTILS:
        if not shutil.which(tool) and not args.no_iface:
            log(f'note: {tool} is not installed on this machine (can-utils)')
    work = pathlib.Path(tempfile.mkdtemp(prefix='vcan-host-'))
    created = False
    try:
        for local, guest in args.puts:
            dst = work / guest
            dst.parent.mkdir(parents=True, exist_ok=True)
            copy_out(local, dst)
        script = work / '.vcan-script.sh'
        shutil.copyfile(args.script, script)
        if not args.no_iface:
            created = host_setup_vcan0()
        env = dict(os.environ, VCAN_MODE='host', VCAN_IF='vcan0', VCAN_WORK=str(work))
        env.update(spec.split('=', 1) for spec in args.env)
        t0 = time.monotonic()
        proc = subprocess.Popen(['sh', str(script)] + args.args, cwd=work, env=env,
                                stdin=subprocess.DEVNULL, start_new_session=True)
        try:
            rc = proc.wait(timeout=args.timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            rc = None
        except BaseException:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            raise
        finally:
            try:  # whatever the script left running in the background
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        missing = []
        for guest, local in args.gets:
            src = work / guest
            if os.path.lexists(src):
                copy_out(src, local)
            else:
                missing.append((guest, local))
        if rc is None:
            log(f'error: timeout: the script was still running after {args.timeout:g} s '
                '(host mode) and was killed')
            return EXIT_TIMEOUT
        if rc < 0:
            rc = 128 - rc
        log(f'host mode: script rc={rc} in {time.monotonic() - t0:.1f} s')
        return check_outputs(rc, missing)
    finally:
        if created:
            subprocess.run(['ip', 'link', 'del', 'dev', 'vcan0'], capture_output=True)
        shutil.rmtree(work, ignore_errors=True)


# --- VM mode --------------------------------------------------------------------------------

def run_archive(args, release):
    """The per-run cpio: script, arguments, environment, config, --put files."""
    cpio = Cpio()
    for d in ('vcan', 'work'):
        cpio.dirs.add(d)  # in the base archive already
    cpio.file('vcan/script.sh', pathlib.Path(args.script).read_bytes(), 0o755)
    cpio.file('vcan/args.sh', ('set -- ' + ' '.join(shlex.quote(a) for a in args.args)
                               + '\n').encode())
    cpio.file('vcan/env.sh', ''.join(
        f'export {name}={shlex.quote(value)}\n'
        for name, value in (spec.split('=', 1) for spec in args.env)).encode())
    cpio.file('vcan/gets', ''.join(g + '\n' for g, _ in args.gets).encode())
    deadline = max(1, int(args.timeout) - GUEST_MARGIN_S)
    cpio.file('vcan/config', (f'VCAN_KERNEL_RELEASE={release}\n'
                              f'VCAN_DEADLINE={deadline}\n'
                              f'VCAN_SETUP_IFACE={0 if args.no_iface else 1}\n').encode())
    libs = set()
    for local, guest in args.puts:
        cpio.tree(f'work/{guest}', local)
        for dirpath, _, names in (os.walk(local) if os.path.isdir(local) else [('', [], [local])]):
            for name in names:
                path = os.path.join(dirpath, name)
                if not os.path.islink(path) and elf_interpreter(path):
                    libs.update(shared_libraries(path))
    for lib in sorted(libs):  # a dynamically linked --put executable's libraries
        cpio.file(lib, pathlib.Path(lib).read_bytes(), 0o755)
    return cpio.finish()


def diagnose(console, host_timed_out, timeout):
    """What went wrong when no result came back, from the console."""
    panic = re.search(r'Kernel panic - not syncing:.*', console)
    if panic:
        return EXIT_HARNESS, f'kernel panic: {panic.group(0).strip()}'
    err = re.findall(r'VCAN-HARNESS: error: (.*)', console)
    if err:  # the first one is the cause
        return EXIT_HARNESS, f'VM setup failed: {err[0].strip()}'
    if host_timed_out:
        if 'VCAN-HARNESS: script start' in console:
            where = 'the script had started; the VM did not respond to the watchdog'
        elif 'VCAN-HARNESS: booted' in console:
            where = '/init was setting up modules and vcan0'
        else:
            where = 'the kernel had not reached /init yet (boot too slow for this timeout?)'
        return EXIT_TIMEOUT, (f'timeout: the VM did not finish within {timeout:g} s '
                              f'(+{GRACE_S} s grace); {where}')
    return EXIT_HARNESS, 'the VM stopped without reporting a result'


def run_vm(args):
    qemu = shutil.which('qemu-system-x86_64')
    if not qemu:
        raise HarnessError('qemu-system-x86_64 not found: install qemu-system-x86')
    kernel, release = find_kernel(args.kernel)
    kernel = uncompressed_kernel(kernel, release) or kernel
    base = base_initramfs(release, BASE_MODULES + tuple(args.module))
    with tempfile.TemporaryDirectory(prefix='vcan-vm-') as tmp:
        tmp = pathlib.Path(tmp)
        initrd = tmp / 'initrd.img'
        with open(initrd, 'wb') as f:
            f.write(base.read_bytes())
            f.write(run_archive(args, release))
        disk = tmp / 'out.img'
        with open(disk, 'wb') as f:
            f.truncate(args.out_size << 20)
        cmdline = ('console=ttyS0 panic=-1 oops=panic quiet loglevel=4 mitigations=off '
                   f'{args.append}').strip()
        cmd = [qemu, '-accel', 'tcg', '-cpu', 'max', '-m', args.mem, '-nographic',
               '-nodefaults', '-serial', 'stdio', '-no-reboot',
               '-kernel', str(kernel), '-initrd', str(initrd), '-append', cmdline,
               '-drive', f'file={disk},format=raw,if=virtio']
        t0 = time.monotonic()
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT)
        chunks = []

        def pump():
            for chunk in iter(lambda: proc.stdout.read1(65536), b''):
                chunks.append(chunk)
                if args.verbose:
                    sys.stderr.buffer.write(chunk)
                    sys.stderr.flush()

        reader = threading.Thread(target=pump, daemon=True)
        reader.start()
        host_timed_out = False
        try:
            proc.wait(timeout=args.timeout + GRACE_S)
        except subprocess.TimeoutExpired:
            host_timed_out = True
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        reader.join(5)
        wall = time.monotonic() - t0
        console = b''.join(chunks).decode(errors='replace').replace('\r\n', '\n')
        if args.console:
            pathlib.Path(args.console).write_text(console)

        result = {}
        try:
            with tarfile.open(disk, 'r:') as tar:
                for member in tar:
                    name = member.name.removeprefix('./')
                    if member.isfile() and name in ('rc', 'stdout', 'stderr', 'timedout',
                                                    'error', 'missing'):
                        result[name] = tar.extractfile(member).read()
                if 'rc' in result or 'timedout' in result:
                    safe = {'filter': 'tar'} if hasattr(tarfile, 'tar_filter') else {}
                    tar.extractall(tmp / 'result', **safe)
        except tarfile.ReadError:
            pass  # nothing written: diagnosed below

        def console_tail():
            text = re.sub(r'\x1b(\[[0-9;?]*[A-Za-z]|c)', '', console)  # SeaBIOS's escapes
            lines = text.rstrip('\n').split('\n')[-CONSOLE_TAIL:]
            log('last console lines:\n' + '\n'.join('  | ' + l for l in lines))

        if 'error' in result:
            console_tail()
            log(f'error: VM setup failed: {result["error"].decode(errors="replace").strip()}')
            return EXIT_HARNESS
        if 'rc' not in result and 'timedout' not in result:
            status, msg = diagnose(console, host_timed_out, args.timeout)
            console_tail()
            log(f'error: {msg} (qemu ran {wall:.1f} s)')
            return status

        sys.stdout.buffer.write(result.get('stdout', b''))
        sys.stdout.flush()
        sys.stderr.buffer.write(result.get('stderr', b''))
        sys.stderr.flush()
        missing_idx = {int(x) for x in result.get('missing', b'').split()}
        missing = []
        for i, (guest, local) in enumerate(args.gets):
            src = tmp / 'result' / 'get' / str(i)
            if i in missing_idx or not os.path.lexists(src):
                missing.append((guest, local))
            else:
                copy_out(src, local)
        start = re.search(r'script start uptime=([\d.]+)', console)
        end = re.search(r'script end rc=\d+ uptime=([\d.]+)', console)
        timing = (f'boot {float(start.group(1)):.1f} s, script '
                  f'{float(end.group(1)) - float(start.group(1)):.1f} s, '
                  if start and end else '')
        if 'timedout' in result:
            booted = f', boot included: {float(start.group(1)):.1f} s' if start else ''
            log(f'error: timeout: the script was still running {args.timeout - GUEST_MARGIN_S:g} s '
                f'after the VM started (--timeout {args.timeout:g} s{booted}) and was killed; '
                'its output so far is above')
            return EXIT_TIMEOUT
        rc = int(result['rc'])
        log(f'vm: script rc={rc} ({timing}qemu total {wall:.1f} s)')
        return check_outputs(rc, missing)


def main(argv):
    try:
        args = parse_args(argv)
        mode = args.mode
        if mode == 'auto':
            mode = 'host' if host_has_vcan() else 'vm'
        return run_host(args) if mode == 'host' else run_vm(args)
    except HarnessError as e:
        log(f'error: {e}')
        return EXIT_HARNESS
    except KeyboardInterrupt:
        log('interrupted')
        return 130


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
