#!/bin/sh
# /init of the vcan test VM: the initramfs tests/vcan/run_in_vm.py builds runs it as PID 1
# (busybox ash). It mounts the pseudo file systems, loads the modules listed in
# /vcan/modules.list (dependencies first), brings up vcan0, runs /vcan/script.sh in /work
# under a watchdog, then writes the results as a tar onto the raw disk /dev/vda and reboots;
# QEMU runs with -no-reboot, so the reboot ends it.
#
# Results (the tar's members): rc (the script's exit status), stdout, stderr, timedout (the
# watchdog killed the script), error (the harness itself failed here), get/N (the N-th
# requested output), missing (indices of requested outputs that did not exist).
# Progress goes to the console as "VCAN-HARNESS: ..." lines, which the host parses when no
# result arrives (panic, hang).

PATH=/usr/sbin:/usr/bin:/sbin:/bin
HOME=/root
export PATH HOME
OUT=/tmp/.vcan-out

say() { echo "VCAN-HARNESS: $*"; }
uptime_s() { cut -d' ' -f1 /proc/uptime; }

halt_vm() {
    sync
    reboot -f
    # reboot -f only returns on failure: try the kernel directly, then wait for the host's
    # timeout rather than letting PID 1 exit (a panic).
    echo b >/proc/sysrq-trigger
    while :; do sleep 60; done
}

finish() {
    if [ ! -b /dev/vda ]; then
        say "error: no output disk /dev/vda; results lost"
        halt_vm
    fi
    if tar -cf /dev/vda -C "$OUT" .; then
        say "results written"
    else
        say "error: writing the results to /dev/vda failed (output disk too small? see --out-size)"
    fi
    halt_vm
}

fail() {
    say "error: $*"
    echo "$*" >"$OUT/error"
    finish
}

mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
mkdir -p /dev/pts /dev/shm "$OUT"
mount -t devpts devpts /dev/pts
mount -t tmpfs tmpfs /dev/shm
say "booted uptime=$(uptime_s)"

[ -r /vcan/config ] || fail "/vcan/config missing from the initramfs"
. /vcan/config

while read -r mod; do
    [ -n "$mod" ] || continue
    insmod "/lib/modules/$VCAN_KERNEL_RELEASE/$mod" || fail "insmod $mod failed"
done </vcan/modules.list

# The output disk's driver probes asynchronously: wait up to 10 s for the node.
n=0
while [ ! -b /dev/vda ]; do
    n=$((n + 1))
    [ "$n" -le 100 ] || { say "error: /dev/vda did not appear"; halt_vm; }
    usleep 100000
done

ip link set lo up
if [ "$VCAN_SETUP_IFACE" = 1 ]; then
    { ip link add dev vcan0 type vcan && ip link set up vcan0; } ||
        fail "could not set up vcan0 (ip link add dev vcan0 type vcan)"
fi

VCAN_MODE=vm
VCAN_IF=vcan0
VCAN_WORK=/work
TMPDIR=/tmp
export VCAN_MODE VCAN_IF VCAN_WORK TMPDIR
[ -r /vcan/env.sh ] && . /vcan/env.sh
cd /work || fail "no /work"

now=$(uptime_s)
budget=$((VCAN_DEADLINE - ${now%.*}))
[ "$budget" -ge 1 ] || budget=1
say "script start uptime=$now budget=${budget}s"
# The script's arguments: /vcan/args.sh is "set -- 'arg' ..." (shell-quoted by the host).
(. /vcan/args.sh && exec sh /vcan/script.sh "$@") </dev/null >"$OUT/stdout" 2>"$OUT/stderr" &
pid=$!
(sleep "$budget" && : >"$OUT/timedout" && kill -KILL "$pid") >/dev/null 2>&1 &
watchdog=$!
wait "$pid"
rc=$?
kill "$watchdog" 2>/dev/null
if [ -e "$OUT/timedout" ] && [ "$rc" -ne 137 ]; then
    rm -f "$OUT/timedout" # finished just as the watchdog fired
fi
say "script end rc=$rc uptime=$(uptime_s)"

mkdir -p "$OUT/get"
i=0
while IFS= read -r path; do
    if [ -e "$path" ] || [ -L "$path" ]; then
        cp -a "$path" "$OUT/get/$i" || fail "could not copy $path for the host"
    else
        echo "$i" >>"$OUT/missing"
    fi
    i=$((i + 1))
done </vcan/gets
echo "$rc" >"$OUT/rc"
finish
