#!/usr/bin/env bash
# Idempotent setup: system packages, .venv, and the project in editable mode with dev extras.
# Each step checks first and does nothing when it is already done.
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES=(libusb-1.0-0 chromium)
PYTHON=${PYTHON:-python3.11}
VENV=.venv
STAMP="$VENV/.installed"

missing=()
for pkg in "${APT_PACKAGES[@]}"; do
    dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
    echo "setup: installing system packages: ${missing[*]}"
    SUDO=""
    [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    $SUDO apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" \
        > /tmp/s3dsg-apt.log || { cat /tmp/s3dsg-apt.log; exit 1; }
fi

if [ ! -x "$VENV/bin/python" ]; then
    echo "setup: creating $VENV with $PYTHON"
    "$PYTHON" -m venv "$VENV"
fi

# Reinstall only when the dependency list changed since the last install.
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
have=$(cat "$STAMP" 2>/dev/null || true)
if [ "$want" != "$have" ] || ! "$VENV/bin/python" -c "import s3dsg" 2>/dev/null; then
    echo "setup: installing the project into $VENV"
    "$VENV/bin/python" -m pip install -q --upgrade pip
    # The CPU build of torch lies on disk; installing it first keeps pip from resolving a
    # CUDA build for anny (see ../shared/reference/conventions.md).
    "$VENV/bin/python" -m pip install -q "torch==2.13.0"
    # The ray extra: the benchmark batch's Ray executor, which the tests run.
    "$VENV/bin/python" -m pip install -q -e ".[dev,ray]"
    # pysolotools (the SOLO reader the tests use) pins numpy~=1.23 and pandas~=1.4, which do
    # not build on Python 3.11; its reader runs on current ones, so install it without them.
    "$VENV/bin/python" -m pip install -q --no-deps "pysolotools==0.3.17"
    echo "$want" > "$STAMP"
fi
echo "setup: ready ($VENV)"
