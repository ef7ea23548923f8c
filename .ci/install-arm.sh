#!/usr/bin/env bash
# Toolchain of the embedded checks (tests/test_embedded_arm.py, `make c-check`):
# Debian's arm-none-eabi GCC with newlib, QEMU for the mps2 Cortex-M boards, and
# clang for the second-compiler warning build. Idempotent; needs root (or sudo).
set -euo pipefail

PACKAGES=(gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm clang make gcc)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-arm: all present (${PACKAGES[*]})"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
arm-none-eabi-gcc --version | head -n 1
qemu-system-arm --version | head -n 1
