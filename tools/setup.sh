#!/usr/bin/env bash
# Installs every Debian 12 package the project needs, and nothing else, then fetches the
# kernel the HIL VM boots (tests/hil/fetch_kernel.sh: downloaded and unpacked into
# .cache/hil, not installed). Idempotent and non-interactive: what is present is skipped.
set -euo pipefail

packages=(
  # toolchain and build
  build-essential cmake ninja-build pkg-config python3
  # libraries found with find_package
  libeigen3-dev cyclonedds-dev cyclonedds-tools libopencv-dev libyaml-cpp-dev nlohmann-json3-dev libhwy-dev
  # tests and benchmarks
  googletest libgtest-dev libgmock-dev libbenchmark-dev
  # PyTorch for parity tests, peers and training (Debian's interpreter at /usr/bin/python3);
  # OpenBLAS so torch does not fall back to the reference BLAS; jemalloc for warm peers
  python3-torch python3-numpy python3-tqdm libopenblas0-pthread libjemalloc2
  # CAN: the independent decoder of the codec test (python-can reads candump logs, canmatrix
  # the DBC) and the safety gate's line-coverage check
  python3-can python3-canmatrix gcovr
  # the vcan HIL test (tests/hil): a VM without KVM, its initramfs, and candump / cansend
  qemu-system-x86 busybox-static cpio can-utils
  # V2X: idlc and ddsperf (cyclonedds-tools, above), test credentials for DDS Security, and
  # libFuzzer (Debian's clang-14 with its compiler-rt) for the wire-path fuzzers
  openssl clang-14 libclang-rt-14-dev
  # the AArch64 cross build of platform/ and kernels/ and its tests under emulation
  g++-aarch64-linux-gnu qemu-user-static libhwy-dev:arm64 libgtest-dev:arm64 libgmock-dev:arm64
)

sudo=""
if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
export DEBIAN_FRONTEND=noninteractive

# arm64 packages come from Debian multiarch (the apt-get update below picks up its lists).
if ! dpkg --print-foreign-architectures | grep -qx arm64; then
  echo "setup: enabling the arm64 architecture (multiarch)"
  $sudo dpkg --add-architecture arm64
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup: all ${#packages[@]} Debian packages present"
else
  echo "setup: installing ${missing[*]}"
  $sudo apt-get update -q
  $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

"$(dirname "${BASH_SOURCE[0]}")/../tests/hil/fetch_kernel.sh"
