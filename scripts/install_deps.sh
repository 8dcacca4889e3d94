#!/usr/bin/env bash
# Installs the Debian 12 packages mrf3d needs, only those missing. Idempotent, non-interactive; run as root
# (or with sudo available). Usage: scripts/install_deps.sh [--bench] [--fuzz]
set -euo pipefail
packages=(build-essential cmake ninja-build pkg-config
  libeigen3-dev libtbb-dev libembree-dev libcli11-dev nlohmann-json3-dev libspdlog-dev libfmt-dev
  libpng-dev libjpeg-dev zlib1g-dev libzstd-dev liblzf-dev libnanoflann-dev libfftw3-dev libgtest-dev
  libcairo2-dev libbullet-dev libcgal-dev liblinear-dev python3)
for arg in "$@"; do
  case "$arg" in
    --bench) packages+=(libopen3d-dev libopencv-dev) ;;
    --fuzz) packages+=(clang libclang-rt-14-dev) ;;
    *) echo "install_deps.sh: unknown option $arg" >&2; exit 2 ;;
  esac
done
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "install_deps.sh: installing ${missing[*]}" >&2
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
