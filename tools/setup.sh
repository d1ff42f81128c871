#!/usr/bin/env bash
# Installs the Debian 12 packages springbok needs to build, test and benchmark, if missing.
# Idempotent: packages that are already installed are left alone; apt-get runs only when needed.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libeigen3-dev libtbb-dev libfcl-dev libccd-dev
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  libyaml-cpp-dev libcli11-dev liburdfdom-dev
  liblbfgspp-dev libboost-dev
  # Independent references used only by the tests and the side-by-side benchmarks.
  libdart-utils-urdf-dev libmujoco-dev
  # Debian's MuJoCo CMake target names the qhull headers among its include directories.
  libqhull-dev
)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "setup: all ${#packages[@]} packages present"
  exit 0
fi

echo "setup: installing ${missing[*]}"
sudo_cmd=()
if [[ $(id -u) -ne 0 ]]; then sudo_cmd=(sudo); fi
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
