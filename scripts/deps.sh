#!/usr/bin/env bash
# Installs the Debian packages lodcast builds and tests with, or those named as arguments
# (a benchmark's own: `deps.sh python3-vtk9 xvfb`); does nothing when all are present.
set -euo pipefail

packages=(
  build-essential pkg-config
  liblua5.4-dev
  pocl-opencl-icd ocl-icd-opencl-dev opencl-headers
  libpng-dev libzstd-dev zlib1g-dev
  libteem-dev libnifti2-dev
  zstd
  ffmpeg
)
if [ $# -gt 0 ]; then packages=("$@"); fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "deps: installing ${missing[*]}" >&2
if [ "$(id -u)" -eq 0 ]; then
  sudo=()
elif command -v sudo >/dev/null 2>&1; then
  sudo=(sudo)
else
  echo "deps: need root or sudo to install: ${missing[*]}" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
"${sudo[@]}" apt-get update -qq
"${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
