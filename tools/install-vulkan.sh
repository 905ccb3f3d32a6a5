#!/bin/sh
# A Vulkan device for SAPIEN (ManiSkill3) on a machine without a GPU: Mesa's lavapipe, from Mesa 25.
#
# SAPIEN builds its render materials even for state-only simulation, so it needs a Vulkan device.
# Debian 12's own Mesa 22.3 lavapipe is rejected (it lacks descriptorBindingPartiallyBound);
# Mesa 25.0.7 is accepted: native on Debian 13, from the official bookworm-backports suite on 12.
#
# Run as root on Debian 12/13 it installs what is missing, idempotently; anywhere else it prints
# what to install and exits 0 (ManiSkill is optional: its adapter explains the same at start-up).
set -eu

MESA_BPO="25.0.7-2~bpo12+1"
DRM_BPO="2.4.123-1~bpo12+1"
BACKPORTS_LIST=/etc/apt/sources.list.d/faea-bookworm-backports.sources
# The Vulkan loader and ICD, plus vulkaninfo for diagnosing a rejected device.
BASE_PACKAGES="libvulkan1 mesa-vulkan-drivers vulkan-tools"

say() { echo "install-vulkan: $*"; }

installed_version() { dpkg-query -W -f='${Version}' "$1" 2>/dev/null || true; }

# Mesa's major version as installed (0 when mesa-vulkan-drivers is absent).
mesa_major() {
    v=$(installed_version mesa-vulkan-drivers)
    v=${v#*:}
    echo "${v%%.*}" | grep -E '^[0-9]+$' || echo 0
}

have_all() {
    for p in "$@"; do
        [ -n "$(installed_version "$p")" ] || return 1
    done
}

if [ ! -r /etc/os-release ]; then
    say "not a Debian system; install a Vulkan driver (Mesa >= 25 lavapipe on a CPU-only machine) and libvulkan1."
    exit 0
fi
. /etc/os-release
codename=${VERSION_CODENAME:-}

if have_all $BASE_PACKAGES && [ "$(mesa_major)" -ge 25 ]; then
    say "Mesa $(installed_version mesa-vulkan-drivers) lavapipe already installed"
    exit 0
fi

case "${ID:-}:$codename" in
    debian:bookworm)
        steps="enable bookworm-backports, then: apt-get install -t bookworm-backports mesa-vulkan-drivers=$MESA_BPO libdrm2=$DRM_BPO libdrm-amdgpu1=$DRM_BPO libvulkan1 vulkan-tools"
        ;;
    debian:trixie | debian:forky | debian:sid)
        steps="apt-get install $BASE_PACKAGES"
        ;;
    *)
        say "unsupported system (${PRETTY_NAME:-unknown}): install Mesa >= 25 lavapipe (mesa-vulkan-drivers) and libvulkan1 by hand."
        exit 0
        ;;
esac

if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null; then
    say "ManiSkill needs a Mesa >= 25 Vulkan driver; as root: $steps"
    exit 0
fi

export DEBIAN_FRONTEND=noninteractive
APT_INSTALL="apt-get install -y -qq --no-install-recommends"

if [ "$codename" = bookworm ]; then
    # Enable the official backports suite once (skip when some other source already has it).
    if ! grep -rqs 'bookworm-backports' /etc/apt/sources.list /etc/apt/sources.list.d/; then
        say "enabling bookworm-backports in $BACKPORTS_LIST"
        cat >"$BACKPORTS_LIST" <<'EOF'
Types: deb
URIs: http://deb.debian.org/debian
Suites: bookworm-backports
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
EOF
    fi
    apt-get update -qq
    # Exact versions: the backported Mesa needs the backported libdrm; pinning both keeps the
    # install reproducible instead of following whatever backports carries next.
    say "installing Mesa $MESA_BPO lavapipe from bookworm-backports"
    $APT_INSTALL -t bookworm-backports \
        "mesa-vulkan-drivers=$MESA_BPO" "libdrm2=$DRM_BPO" "libdrm-amdgpu1=$DRM_BPO" libvulkan1 vulkan-tools
else
    apt-get update -qq
    $APT_INSTALL $BASE_PACKAGES
fi

if [ "$(mesa_major)" -lt 25 ]; then
    say "error: mesa-vulkan-drivers is $(installed_version mesa-vulkan-drivers), SAPIEN needs Mesa >= 25" >&2
    exit 1
fi
say "installed mesa-vulkan-drivers $(installed_version mesa-vulkan-drivers)"
