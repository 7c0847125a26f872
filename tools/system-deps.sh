#!/usr/bin/env bash
# The Debian/Ubuntu packages the demo and the tests need; installs the missing ones
# (as root, or through sudo) and does nothing when all are there.
#   libusb-1.0-0            open3d imports it
#   libgl1, libegl1         open3d loads libGL.so.1 and libEGL.so.1 at import
#   mesa-vulkan-drivers     SAPIEN's camera renders on the CPU with Mesa's lavapipe (version 24 or newer:
#                           Debian 12's own Mesa 22 is too old for SAPIEN, the one in bookworm-backports works)
#   graphviz                agm render and the live view draw with dot
#   chromium(-driver)       the live view's test drives headless Chromium
#   python3-venv            make creates .venv
set -euo pipefail

missing=()
python3 -c 'import venv, ensurepip' 2>/dev/null || missing+=(python3-venv)
for p in libusb-1.0-0 libgl1 libegl1 graphviz chromium chromium-driver; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
mesa_ok=1
dpkg-query -W -f='${Version}' mesa-vulkan-drivers 2>/dev/null | grep -Eq '^(2[4-9]|[3-9][0-9])\.' || mesa_ok=0
[ ${#missing[@]} -eq 0 ] && [ $mesa_ok -eq 1 ] && exit 0

if [ "$(id -u)" -eq 0 ]; then SUDO=(); elif command -v sudo >/dev/null; then SUDO=(sudo); else
    echo "missing system packages: ${missing[*]} $([ $mesa_ok -eq 0 ] && echo 'mesa-vulkan-drivers (>= 24)')" >&2
    echo "run this script as root: $0" >&2
    exit 1
fi
export DEBIAN_FRONTEND=noninteractive
backports=()
if [ $mesa_ok -eq 0 ] && grep -qs 'VERSION_CODENAME=bookworm' /etc/os-release; then
    # Mesa >= 24 comes from bookworm-backports on Debian 12 (newer releases have it in main).
    src=/etc/apt/sources.list.d/debian.sources
    if [ -f "$src" ] && ! grep -q bookworm-backports "$src"; then
        "${SUDO[@]}" sed -i 's/^Suites: bookworm bookworm-updates$/Suites: bookworm bookworm-updates bookworm-backports/' "$src"
    fi
    grep -rqs bookworm-backports /etc/apt/sources.list /etc/apt/sources.list.d/ \
        || echo "deb http://deb.debian.org/debian bookworm-backports main" \
           | "${SUDO[@]}" tee /etc/apt/sources.list.d/backports.list >/dev/null
    backports=(-t bookworm-backports)
fi
"${SUDO[@]}" apt-get update -qq
[ ${#missing[@]} -eq 0 ] || "${SUDO[@]}" apt-get install -y -qq "${missing[@]}" >/dev/null
[ $mesa_ok -eq 1 ] || "${SUDO[@]}" apt-get install -y -qq "${backports[@]}" mesa-vulkan-drivers >/dev/null
echo "installed: ${missing[*]} $([ $mesa_ok -eq 0 ] && echo mesa-vulkan-drivers)"
