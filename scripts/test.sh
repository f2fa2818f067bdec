#!/usr/bin/env bash
# The README's test command: lint, type-check and run every test (ROS tests start real processes on loopback DDS).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup_venv.sh
VENV=${TMRP_VENV:-.venv}
export PATH="$PWD/$VENV/bin:$PATH"
# Our machines send nothing beyond loopback: every ROS participant started by the tests discovers on localhost only.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( (RANDOM % 90) + 5 ))}
# numba keys a cached kernel on its own file only: a kernel whose callee in another module changed would load stale
# machine code. The tests compile into a cache named after the hash of every module with numba kernels, so any
# change to one compiles afresh (a few minutes once); the previous caches are removed.
if [ -z "${NUMBA_CACHE_DIR:-}" ]; then
  key=$(grep -rl --include='*.py' '@njit' tmrp_ros | sort | xargs cat | sha256sum | cut -c1-16)
  mkdir -p .numba_cache
  find .numba_cache -mindepth 1 -maxdepth 1 ! -name "$key" -exec rm -rf {} +
  export NUMBA_CACHE_DIR="$PWD/.numba_cache/$key"
fi
ruff check tmrp_ros test
ruff format --check tmrp_ros test
mypy
run_pytest() { python -m pytest "$@"; }
if [ "$(id -u)" = 0 ] && command -v unshare >/dev/null && unshare -n true 2>/dev/null; then
  # a network namespace with loopback only: nothing can leave the machine, whatever a library does
  unshare -n bash -c 'ip link set lo up 2>/dev/null || true; exec python -m pytest "$@"' _ "$@"
else
  run_pytest "$@"
fi
