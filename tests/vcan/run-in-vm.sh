#!/bin/sh
# Runs a shell script where a SocketCAN interface vcan0 is up: in a throw-away QEMU VM
# booting Debian's own kernel (linux-image-amd64, qemu-system-x86_64 -accel tcg) with a
# busybox initramfs, or directly on this machine when its kernel has vcan.
#
#   tests/vcan/run-in-vm.sh [--timeout S] [--put LOCAL[:GUEST]]... [--get GUEST:LOCAL]...
#                           [--env NAME=VALUE]... [--vm | --no-vm] [--no-iface]
#                           [--module NAME]... [-v] [--console FILE] -- SCRIPT [ARG]...
#
# SCRIPT runs with POSIX sh (busybox ash in the VM) in a fresh work directory, $VCAN_WORK
# (/work in the VM), with vcan0 up ($VCAN_IF) and $VCAN_MODE set to vm or host. GUEST paths
# are relative to the work directory: --put copies a file or directory in before (its
# basename if no GUEST is given; a dynamically linked executable gets its shared libraries
# in the VM too), --get copies one out afterwards, also when the script failed. The script's
# stdout and stderr become this command's (in the VM they are printed after it ended); a
# short "run-in-vm: ..." summary goes to stderr. The guest has busybox (every applet, `ip`
# included), candump, canplayer, cansend and cangen.
#
# Exit status: the script's; 124 if it ran out of --timeout (default 120 s, the boot
# included; the output so far is printed and the --get files that exist are copied); 125 if
# the harness or the VM failed (kernel panic, missing module or package, a --get file the
# script did not create although it succeeded). A failure never hangs: QEMU is killed 3 s
# after the timeout at the latest.
#
# Where it runs: by default on this machine if its kernel has SocketCAN and vcan0 exists or
# can be created (as root: ip link add dev vcan0 type vcan; a vcan0 the harness creates is
# deleted afterwards), in the VM otherwise. --vm or VCAN_MODE=vm forces the VM, --no-vm or
# VCAN_MODE=host this machine; --no-iface skips the vcan0 set-up (a script that needs no
# CAN runs on any machine in host mode). Host mode shares the machine's vcan0 with anything
# else using it, the VM has its own.
#
# How: tests/vcan/run_in_vm.py (Python 3 standard library) builds the initramfs, cached in
# build/vcan/ and rebuilt when any input changes, and boots the kernel's ELF payload
# (extracted once, also cached there) through QEMU's PVH entry, which saves the kernel's
# own decompression; init.sh is the VM's /init. Files go in as a second cpio archive
# appended to the initramfs (mind the VM's 512 MiB of RAM, --mem), come out as a tar the
# guest writes onto a sparse raw virtio disk (256 MiB, --out-size), which also carries the
# exit status. Packages (scripts/apt-packages.txt): linux-image-amd64, busybox-static,
# qemu-system-x86, can-utils. Boot to result is about 3.5 s here.
#
# Running the simulator on vcan0 (static binaries from the host build run as they are; a
# dynamically linked one works too, its libraries are copied by ldd):
#   gcc -static ... -o build/vcan-sim/armpose-sim      # or any host build of it
#   cat >build/vcan-sim/live.sh <<'EOF'
#   candump -L "$VCAN_IF" >bus.log &
#   ./armpose-sim --can "$VCAN_IF" --input session.csv --output posture.csv
#   rc=$?; kill $!; exit $rc
#   EOF
#   tests/vcan/run-in-vm.sh --timeout 120 --put build/vcan-sim/armpose-sim \
#       --put build/demo/session.csv --get posture.csv:build/vcan-sim/posture.csv \
#       --get bus.log:build/vcan-sim/bus.log -- build/vcan-sim/live.sh
# -v shows the VM console live, --console FILE keeps it; --module can-bcm (etc.) loads
# more kernel modules in the VM.
exec python3 "$(dirname "$0")/run_in_vm.py" "$@"
