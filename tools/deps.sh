#!/usr/bin/env bash
# Installs what a stock Debian 12 lacks for ffm: apt packages and the project venv (.venv).
# Idempotent: a second run checks and returns in seconds. Run as root or with sudo available.
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES=(
  build-essential pkg-config clang
  libode-dev libeigen3-dev libtinyxml2-dev liburdfdom-tools
  liblcm-dev liblcm-bin libglib2.0-dev
  libcmocka-dev
  libdnnl-dev      # oneDNN: training's native DDPG update (training/native/ffm_update.cpp, agent.update = "native")
  python3 python3-venv python3-dev
  iproute2 util-linux procps
  gcc-arm-none-eabi libnewlib-arm-none-eabi gcc-arm-linux-gnueabihf libc6-dev-armhf-cross qemu-user
  gcc-aarch64-linux-gnu libc6-dev-arm64-cross
  libclang-rt-14-dev cppcheck clang-tidy valgrind
  chromium
)
# node and npm build the replay viewer (logtools/replay: npm ci, esbuild) and drive chromium in its test
# (playwright-core). A node that is already installed (another distribution's nodejs, which carries its own
# npm) is kept: Debian's npm package would conflict with it.
command -v node >/dev/null || APT_PACKAGES+=(nodejs)
command -v npm >/dev/null || APT_PACKAGES+=(npm)
# ray: training/sweep.py (make sweep); pinned, its cluster protocol must match across nodes
# mcap, foxglove-sdk: logtools mcap (the MCAP writer and reader; the foxglove.* scene schemas); pinned, the
# schemas written into every MCAP come from them
# casadi (its IPOPT inside the wheel): training/time_optimal.py, the time-optimal reference (make time-optimal)
# pytest-xdist: the Python test directories whose tests each bring their own namespace run on both cores
# (PYTEST_PAR in the Makefile); pinned, its `--dist loadfile` keeps a module's fixtures in one worker
PY_PACKAGES=(torch numpy lcm gymnasium matplotlib pytest pytest-xdist==3.8.0 tqdm stable-baselines3 onnx onnxruntime
             ray==2.60.0 mcap==1.6.0 foxglove-sdk==0.30.3 casadi==3.8.2)

sudo_if_needed() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }

missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "deps: installing apt packages: ${missing[*]}"
  sudo_if_needed env DEBIAN_FRONTEND=noninteractive apt-get update -q
  sudo_if_needed env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# Debian's python3, never a pyenv shim: the venv must match python3-dev's headers.
PY=/usr/bin/python3
if [ ! -x .venv/bin/python ]; then
  echo "deps: creating .venv"
  "$PY" -m venv .venv
fi
if ! .venv/bin/python -c "import torch, numpy, lcm, gymnasium, matplotlib, pytest, tqdm, stable_baselines3, onnx, onnxruntime, ray, mcap, foxglove, casadi
import importlib.metadata as md
assert ray.__version__ == '2.60.0' and md.version('mcap') == '1.6.0' and md.version('foxglove-sdk') == '0.30.3'
assert md.version('pytest-xdist') == '3.8.0'" 2>/dev/null; then
  echo "deps: installing Python packages into .venv (torch is large: a few minutes)"
  .venv/bin/pip install -q --upgrade pip
  .venv/bin/pip install -q "${PY_PACKAGES[@]}"
fi
# The Python parts are one package, `ffm` (pyproject.toml), installed editable: imports and the console
# scripts (ffm-fly, ffm-train, ...) resolve to the tree's files. No sys.path or PYTHONPATH anywhere.
site=$(.venv/bin/python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
rm -f "$site/ffm-repo.pth"   # the path file of earlier versions of this script
if ! .venv/bin/python -c "import importlib.util as u, ffm; assert u.find_spec('ffm.training') and ffm.REPO.samefile('.')" 2>/dev/null; then
  echo "deps: installing the ffm package (editable)"
  mkdir -p build
  if ! .venv/bin/pip install --no-deps -e . > build/pip-ffm.log 2>&1; then
    cat build/pip-ffm.log >&2; echo "deps: the ffm package did not install (log above: build/pip-ffm.log)" >&2; exit 1
  fi
fi
echo "deps: ok"
