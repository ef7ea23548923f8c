#!/usr/bin/env bash
# Toolchain of the embedded checks (tests/test_embedded_arm.py, `make c-check`):
# Debian's arm-none-eabi GCC with newlib, QEMU for the mps2 Cortex-M boards, and
# clang for the second-compiler warning build; libFuzzer and the clang sanitizer
# runtimes for the fuzz target (tests/test_fuzz.py, `make fuzz`), llvm for its
# coverage report. Idempotent; needs root (or sudo).
set -euo pipefail

PACKAGES=(gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm clang make gcc llvm)
# libFuzzer and the ASan/UBSan runtimes of clang N are in libclang-rt-N-dev (Debian
# 12 and later; before, in libclang-common-N-dev, which clang already pulls in).
clang_rt_package() {
  local major
  major=$(clang --version 2>/dev/null | sed -n 's/.*clang version \([0-9]*\).*/\1/p' | head -n 1) || true
  if [ -n "$major" ] && apt-cache show "libclang-rt-$major-dev" >/dev/null 2>&1; then
    echo "libclang-rt-$major-dev"
  fi
}

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
rt=$(clang_rt_package)
if [ -n "$rt" ] && ! dpkg-query -W -f='${Status}' "$rt" 2>/dev/null | grep -q "install ok installed"; then
  missing+=("$rt")
fi
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-arm: all present (${PACKAGES[*]}${rt:+ $rt})"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
# clang was missing before: its runtime package is known only now.
rt=$(clang_rt_package)
if [ -n "$rt" ] && ! dpkg-query -W -f='${Status}' "$rt" 2>/dev/null | grep -q "install ok installed"; then
  $SUDO apt-get install -y -qq --no-install-recommends "$rt"
fi
arm-none-eabi-gcc --version | head -n 1
qemu-system-arm --version | head -n 1
clang --version | head -n 1
