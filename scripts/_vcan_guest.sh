#!/usr/bin/env bash
# Inside the VM of scripts/test-vcan (run by virtme-ng as root): create the vcan interfaces, run
# the vcan tests, hand pytest's exit code to the host through the writable folder RUN.
#
#   bash scripts/_vcan_guest.sh RUN TEST_FILE... [PYTEST_ARGS...]
#
# The guest sees the host's files read-only except RUN's parent (--rwdir): pytest must not write
# its cache or byte code into the tree, and numba loads the generic-CPU cache the host built there.
set -uo pipefail
run="$1"
shift
date +%s >"$run/guest_started"
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
hypervisor=$(dmesg | grep -m1 -o 'Hypervisor detected: .*' || true)
echo "guest: $(uname -r), $(nproc) CPUs, $(awk '/MemTotal/ {print $2 / 1024 " MB"}' /proc/meminfo)," \
    "${hypervisor:-no hypervisor detected (TCG: the CPU is emulated)}"
# an emulated CPU: the tests give hil the settings such a CPU needs (tests/vcan/conftest.py)
[ -z "$hypervisor" ] && export HIL_VCAN_EMULATED=1
# Python's files from the host's read-only disk image (scripts/test-vcan), each mounted over its
# own path: 9p would make every import a round trip through the emulator
if [ -f "$run/image_mounts" ]; then
    modprobe virtio_blk && modprobe ext4 && mkdir -p /run/hil-image &&
        mount -o ro /dev/vda /run/hil-image || { echo "guest: cannot mount the image" >&2
                                               echo 1 >"$run/pytest_rc"; exit 1; }
    while read -r dir; do
        mount --bind "/run/hil-image$dir" "$dir" || { echo 1 >"$run/pytest_rc"; exit 1; }
    done <"$run/image_mounts"
    echo "guest: image mounted over $(tr '\n' ' ' <"$run/image_mounts")"
fi
setup() {
    modprobe vcan && modprobe can_raw &&
    ip link add vcan0 type vcan && ip link set vcan0 mtu 16 && ip link set up vcan0 &&
    ip link add vcan1 type vcan && ip link set vcan1 mtu 72 && ip link set up vcan1
}
if ! setup; then
    echo "guest: could not create vcan0/vcan1" >&2
    echo 1 >"$run/pytest_rc"
    exit 1
fi
ip -brief link show type vcan
# a reader process (can.logger, candump) on the emulated CPU falls behind the target's catch-up
# bursts; with the default receive queue (212992 bytes) the kernel dropped two thirds of the
# target's frames at such a reader: give every socket a queue of 32 MiB
sysctl -q -w net.core.rmem_default=33554432 net.core.rmem_max=33554432
softnet_drops() {  # frames dropped at the CPUs' backlogs since boot (/proc/net/softnet_stat, hex)
    local n=0 _a b _rest
    while read -r _a b _rest; do n=$(( n + 16#$b )); done </proc/net/softnet_stat
    echo "$n"
}
export NUMBA_CPU_NAME=generic NUMBA_CACHE_DIR="${run%/run}/numba_cache" PYTHONDONTWRITEBYTECODE=1
# temporary files on a tmpfs of the guest's own: 9p cannot truncate an unlinked open file, which
# pytest's output capture does
mkdir -p /run/hil-tmp && mount -t tmpfs -o size=512m tmpfs /run/hil-tmp
export HIL_VCAN_FD_CHANNEL=vcan1 HIL_VCAN_REQUIRED=1 TMPDIR=/run/hil-tmp HOME="$run/home"
export MPLCONFIGDIR="$run/mpl" PYTHONUNBUFFERED=1
unset NUMBA_CPU_FEATURES
mkdir -p "$HOME" "$MPLCONFIGDIR"
t=$(date +%s)
# (each Python process here pays its imports again: 'import numba, can, cantools' alone took 26 s)
"$root/.venv/bin/python" -m pytest -p no:cacheprovider --basetemp="$run/pytest" -m vcan -rA \
    --durations=0 --junitxml="$run/junit.xml" "$@" 2>&1 | tee "$run/pytest.log"
rc=${PIPESTATUS[0]}
echo $(( $(date +%s) - t )) >"$run/guest_tests_s"
# pytest's own start-up (interpreter, plugins, conftest imports): its session's start time
started=$(grep -o -m1 'timestamp="[^"]*"' "$run/junit.xml" 2>/dev/null | cut -d'"' -f2)
[ -n "$started" ] && echo "guest: pytest's session started $(( $(date -d "$started" +%s) - t )) s" \
    "after its launch, ended $(( $(date +%s) - t )) s after it"
echo "guest: frames dropped at the CPUs' backlogs during the tests: $(softnet_drops)"
# in the VM every vcan test must run: a skip there is a broken set-up, not a missing kernel
if [ "$rc" -eq 0 ] && grep -q 'skipped="[1-9]' "$run/junit.xml"; then
    echo "guest: FAILED: vcan tests skipped in the VM (see the summary above)"
    rc=1
fi
echo "$rc" >"$run/pytest_rc"
