#!/usr/bin/env bash
# Installs every build and test dependency of hopper on Debian 12 (run as root).
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
PKGS=(build-essential cmake pkg-config git
      libeigen3-dev libhdf5-dev hdf5-tools nlohmann-json3-dev
      libgtest-dev libgmock-dev libbenchmark-dev libtbb-dev
      python3-h5py  # the tests check that h5py reads our files
      libvtk9-dev libosmesa6-dev  # render/: VTK 9.1 drawn off-screen through OSMesa
      libcpp-httplib-dev  # server/
      chromium)  # the dashboard's browser test (driven by playwright-core from npm, below)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
# Node and npm for the browser test's driver; a machine that has them already (e.g. from
# NodeSource) keeps its own.
if ! command -v npm >/dev/null 2>&1; then
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends nodejs npm
fi
# The dashboard's charting library (uPlot), served by hopper serve from web_static/node_modules.
web="$(cd "$(dirname "$0")/../web_static" && pwd)"
if [ ! -f "$web/node_modules/uplot/dist/uPlot.iife.min.js" ]; then
  (cd "$web" && npm ci --no-audit --no-fund)
fi
