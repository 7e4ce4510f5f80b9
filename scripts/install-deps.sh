#!/usr/bin/env bash
# Installs exactly the Debian 12 packages that citypose's build, tests and tools need.
# Idempotent; safe to re-run. Needs root (or sudo).
set -euo pipefail
SUDO=""
if [ "$(id -u)" != "0" ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
PKGS=(
  cmake ninja-build g++ pkg-config
  libgtest-dev libgmock-dev libbenchmark-dev
  libopencv-dev libeigen3-dev libgeographiclib-dev
  libboost-dev libboost-program-options-dev
  nlohmann-json3-dev libosmium2-dev libprotobuf-dev protobuf-compiler
  libexpat1-dev zlib1g-dev libbz2-dev libexif-dev
  osmium-tool curl jq
)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}"
  $SUDO apt-get -o DPkg::Lock::Timeout=600 update -q
  $SUDO apt-get -o DPkg::Lock::Timeout=600 install -y -q --no-install-recommends "${missing[@]}"
else
  echo "install-deps: all ${#PKGS[@]} packages present"
fi
