#!/usr/bin/env bash
# Every test of regler: the Rust workspace (cargo test) and the Python package (pytest:
# bindings, the Pinocchio cross-check, the CLI bit-for-bit match, Dask, the README and guides'
# examples (Python and the offline shell lines),
# the 3-D viewer in headless chromium).
# Makes its own virtual environment (.venv, or $REGLER_VENV) and installs what it needs there;
# any suite that cannot run fails the script.
set -euo pipefail
cd "$(dirname "$0")"

echo "== Rust: cargo test --release --workspace"
cargo test --release --workspace

echo "== Browser: Debian chromium and chromium-driver (the viewer's test)"
if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
    sudo=""
    if [ "$(id -u)" != 0 ]; then sudo="sudo"; fi
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq chromium chromium-driver >/dev/null
fi
chromium --version

venv="${REGLER_VENV:-.venv}"
echo "== Python: virtual environment $venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
venv="$(cd "$venv" && pwd)"
export PATH="$venv/bin:$PATH"
export PIP_DISABLE_PIP_VERSION_CHECK=1
python -m pip install --quiet -r python/requirements-test.txt
echo "== Python: pip install . (builds the extension with maturin)"
python -m pip install --quiet --no-build-isolation --force-reinstall --no-deps .

echo "== Python: pytest python/tests"
python -m pytest -q python/tests
