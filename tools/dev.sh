#!/usr/bin/env bash
# One entry point for people and CI. Every command does the whole set-up first (Debian
# packages, configure, build), so it works the same on a fresh machine and a warm one.
#
#   tools/dev.sh demo    set up, build, run the default SIL scenario with pictures, then the
#                        runtime's cycle over the recorded scans
#   tools/dev.sh test    set up, build, and run the whole test suite (release, then the
#                        unit tests under AddressSanitizer + UBSan, the tests of threaded
#                        code under ThreadSanitizer, and the AArch64 cross build of
#                        platform/ and kernels/ under qemu)
#   tools/dev.sh build [PRESET]   set up and build one preset (default: release)
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
jobs=$(nproc)

step() { printf '\n== %s\n' "$*"; }

setup() {
  step "set-up: Debian packages"
  tools/setup.sh
}

build() {
  local preset="$1"
  step "build: $preset"
  cmake --preset "$preset" >/dev/null
  cmake --build --preset "$preset" -j "$jobs"
}

run_tests() {
  local preset="$1"
  shift
  step "test: $preset $*"
  ctest --preset "$preset" -j "$jobs" "$@"
}

# ThreadSanitizer has something to check only where threads share memory: the lock-free
# hand-over and the logger (platform), the executor and the cycle (runtime), the drivers,
# CAN and V2X. The kernels, the perception graph and the SIL are single-threaded, and ASan
# runs their tests; building them under TSan too took 7 of the 68 minutes of a fresh
# `tools/dev.sh test` on a 2-core host. Each test here is an executable of the same name.
# The DDS tests are in-process (two links, or a link and a secure peer process) and reach
# dds_link.cpp with Cyclone's own threads running.
tsan_tests=(platform_unit_tests platform_concurrency_tests runtime_unit_tests cycle_tests drivers_unit_tests
  can_unit_tests can_socketcan_tests v2x_unit_tests v2x_dds_tests v2x_security_tests sanitizer_canary)

build_tsan_tests() {
  step "build: tsan (${tsan_tests[*]})"
  cmake --preset tsan >/dev/null
  cmake --build --preset tsan -j "$jobs" --target "${tsan_tests[@]}"
}

shared_scans() {
  local dir="$root/../shared/data/real_lidar"
  if [ ! -d "$dir" ]; then
    echo "demo: recorded scans not found at $dir (the shared data beside the project)" >&2
    exit 1
  fi
  echo "$dir"
}

cmd="${1:-}"
case "$cmd" in
  demo)
    setup
    build release
    mkdir -p build/demo
    step "demo: SIL run of the default scenario (pedestrian_crossing, the expert driving), BEV pictures in build/demo/frames"
    rm -rf build/demo/frames
    build/release/tools/s2d sil run --scenario pedestrian_crossing --seed 1 --render build/demo/frames \
      --render-every 5 --json build/demo/sil_run.json
    step "demo: s2d-runtime, 100 ms cycle on the steady clock over $(shared_scans)"
    build/release/tools/s2d-runtime --config runtime/config/runtime.yaml --scans "$(shared_scans)" \
      --cycles 50 --stats-json build/demo/stats.json
    ;;
  test)
    setup
    build release
    run_tests release
    build asan
    run_tests asan -L unit
    build_tsan_tests
    run_tests tsan -R "^($(IFS='|'; echo "${tsan_tests[*]}"))(_shared_data)?\$"
    build arm64
    run_tests arm64 -L arm
    step "all tests passed"
    ;;
  build)
    setup
    build "${2:-release}"
    ;;
  *)
    echo "usage: tools/dev.sh demo|test|build [PRESET]" >&2
    exit 2
    ;;
esac
