#!/usr/bin/env bash
# Installs what the virtual-machine harness needs, once: a stock Debian kernel with vcan, vivid and
# v4l2loopback modules, QEMU, virtme-ng (boots that kernel over this machine's root filesystem),
# can-utils and v4l-utils as the independent peers. Idempotent: a second run installs nothing.
set -euo pipefail

VNG_VENV="${STAIR_VNG_VENV:-/opt/vng}"
packages=(qemu-system-x86 linux-image-amd64 linux-headers-amd64 v4l2loopback-dkms busybox-static
          can-utils v4l-utils python3-venv)

missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
    echo "vm setup: installing ${missing[*]}"
    apt-get update -q
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}"
fi
if [[ ! -x "$VNG_VENV/bin/vng" ]]; then
    echo "vm setup: installing virtme-ng into $VNG_VENV"
    python3 -m venv "$VNG_VENV"
    "$VNG_VENV/bin/pip" install -q virtme-ng
fi

# The newest installed stock kernel, and its v4l2loopback module (dkms builds it on install; build it
# here if the kernel came after the module package).
kernel="$(ls /boot/vmlinuz-*-amd64 | sort -V | tail -n1)"
version="${kernel#/boot/vmlinuz-}"
if ! find "/lib/modules/$version" -name 'v4l2loopback.ko*' | grep -q .; then
    echo "vm setup: building v4l2loopback for $version"
    dkms autoinstall -k "$version"
fi
echo "vm setup: kernel $kernel, vng $("$VNG_VENV/bin/vng" --version 2>/dev/null | head -n1)"
