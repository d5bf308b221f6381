#!/usr/bin/env bash
# Fetches the Debian kernel the HIL VM boots: the versioned package that linux-image-amd64
# depends on (linux-image-<abi>-amd64), downloaded with apt-get download and unpacked with
# dpkg -x into CACHE/<package>_<version>/, with CACHE/current pointing at it. Nothing is
# installed on the host. Idempotent: an unpacked version is kept and not fetched again; when
# apt cannot be asked (offline), an existing unpacked kernel is used.
#   fetch_kernel.sh [CACHE]   (default: $S2D_HIL_CACHE, else <repo>/.cache/hil)
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cache="${1:-${S2D_HIL_CACHE:-$root/.cache/hil}}"
mkdir -p "$cache"

package=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/ {print $2; exit}')
version=""
[ -n "$package" ] && version=$(apt-cache policy "$package" | awk '/Candidate:/ {print $2; exit}')
if [ -z "$package" ] || [ -z "$version" ] || [ "$version" = "(none)" ]; then
  if [ -e "$cache/current/.complete" ]; then
    echo "hil kernel: apt knows no linux-image-amd64; keeping $(readlink "$cache/current")"
    exit 0
  fi
  echo "hil kernel: apt-cache knows no linux-image-amd64 dependency (run apt-get update)" >&2
  exit 1
fi

dir="$cache/${package}_${version}"
if [ ! -e "$dir/.complete" ]; then
  echo "hil kernel: fetching $package $version into $dir"
  tmp=$(mktemp -d "$cache/.fetch.XXXXXX")
  trap 'rm -rf "$tmp"' EXIT
  # apt-get download writes into the current directory; as root it warns that the _apt
  # user cannot write there, which is harmless.
  (cd "$tmp" && apt-get download -q "$package=$version" 2>&1 | grep -v "couldn't be accessed by user '_apt'" || true)
  deb=$(ls "$tmp"/*.deb 2>/dev/null | head -1)
  [ -n "$deb" ] || { echo "hil kernel: apt-get download $package=$version failed" >&2; exit 1; }
  rm -rf "$dir"
  dpkg -x "$deb" "$tmp/x"
  # Keep the kernel, its config and the CAN modules (about 10 MB of the 400 unpacked).
  mkdir -p "$dir/boot"
  cp "$tmp"/x/boot/vmlinuz-* "$tmp"/x/boot/config-* "$dir/boot/"
  (cd "$tmp/x" && find lib/modules -path '*/net/can/*' -name '*.ko*' -print0 | cpio -0 -pdm --quiet "$dir")
  touch "$dir/.complete"
fi
ln -sfn "$(basename "$dir")" "$cache/current"
echo "hil kernel: $package $version ($(ls "$dir"/boot/vmlinuz-* | xargs -n1 basename))"
