#!/usr/bin/env bash
# Installs every build and test dependency of hopper on Debian 12 (run as root).
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
PKGS=(build-essential cmake pkg-config git
      libeigen3-dev libhdf5-dev hdf5-tools nlohmann-json3-dev
      libgtest-dev libgmock-dev libbenchmark-dev libtbb-dev
      python3-h5py)  # the tests check that h5py reads our files
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
