#!/usr/bin/env bash
# Create and bring up the SocketCAN virtual interface hil uses by default (vcan0).
#
#   sudo scripts/setup_vcan.sh            # vcan0
#   sudo scripts/setup_vcan.sh vcan1      # another name
#
# Idempotent: an existing, up interface is left as it is. Needs root (CAP_NET_ADMIN) and a kernel
# with the vcan module. Without vcan0, `hil demo` runs on python-can's in-process virtual bus and
# the vcan tests skip.
set -euo pipefail

IFACE="${1:-vcan0}"

if [ "$(id -u)" -ne 0 ]; then
    echo "setup_vcan.sh: needs root to create $IFACE: sudo $0 $*" >&2
    exit 1
fi
if ! command -v ip >/dev/null 2>&1; then
    echo "setup_vcan.sh: 'ip' not found (install iproute2)" >&2
    exit 1
fi

if ip link show "$IFACE" >/dev/null 2>&1; then
    if ! ip -details link show "$IFACE" | grep -q "vcan"; then
        echo "setup_vcan.sh: $IFACE exists but is not a vcan interface; choose another name" >&2
        exit 1
    fi
    echo "setup_vcan.sh: $IFACE exists"
else
    # modprobe where there is one; 'ip link add' also asks the kernel to load the module itself
    if [ ! -d /sys/module/vcan ] && command -v modprobe >/dev/null 2>&1; then
        modprobe vcan 2>/dev/null || true
    fi
    if ! err=$(ip link add dev "$IFACE" type vcan 2>&1); then
        cat >&2 <<EOF
setup_vcan.sh: 'ip link add dev $IFACE type vcan' failed: $err
The kernel ($(uname -r)) most likely has no vcan module.
  - on Debian/Ubuntu it is in the linux-modules-extra-$(uname -r) package:
      sudo apt-get install linux-modules-extra-$(uname -r) && sudo modprobe vcan
  - in a container or VM without it (a cloud kernel, WSL, a minimal guest) SocketCAN is not
    available: use python-can's virtual bus (hil demo does so) or udp_multicast inside a private
    network namespace (see tests/rt_integration/netns.py)
EOF
        exit 2
    fi
    echo "setup_vcan.sh: created $IFACE"
fi

ip link set up "$IFACE"
echo "setup_vcan.sh: $IFACE is up:"
ip -brief link show "$IFACE"
