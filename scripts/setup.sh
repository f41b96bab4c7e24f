#!/usr/bin/env bash
# Prepares a fresh Debian machine with Rust and Python 3: libclang for the fmi crate's bindgen,
# libtbb12 for the Ecos engine, and a local virtual environment .venv with the pinned
# Python packages of requirements.txt. Idempotent: does nothing that is already done.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

apt_install() { # package... : installs Debian packages (as root, or through sudo)
  local sudo=""
  [ "$(id -u)" = 0 ] || sudo="sudo"
  $sudo apt-get update -qq && $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" >/dev/null
}

# fmi-sys runs bindgen at build time, which loads libclang. Decide by what bindgen itself would
# load (scripts/find_libclang.sh mirrors its search): a stock Debian machine has libclang-cpp14,
# which is not libclang and must not count. QCAR_SYSROOT (tests only) points the detection at a
# fake directory tree (tests/python/test_setup.py).
if found="$(scripts/find_libclang.sh "${QCAR_SYSROOT:-}")"; then
  [ -n "${QCAR_SETUP_VERBOSE:-}" ] && echo "setup: libclang found: $found"
else
  echo "setup: no libclang that bindgen can load; installing libclang-dev (needed by fmi-sys)"
  apt_install libclang-dev
  found="$(scripts/find_libclang.sh "${QCAR_SYSROOT:-}")" || { echo "setup: libclang-dev installed, but still no libclang found" >&2; exit 1; }
  echo "setup: libclang installed: $found"
fi

# Ecos (PyPI ecospy), one of the co-simulation engines the test suite runs the FMU in, links
# against oneTBB's runtime, which its wheel does not carry.
if ! ldconfig -p 2>/dev/null | grep -q 'libtbb\.so\.12'; then
  echo "setup: installing libtbb12 (needed by the Ecos engine, PyPI ecospy)"
  apt_install libtbb12
fi

venv="$root/.venv"
stamp="$venv/.requirements.sha256"
want="$(sha256sum requirements.txt | cut -d' ' -f1)"
if [ ! -x "$venv/bin/python" ]; then
  echo "setup: creating .venv"
  python3 -m venv "$venv"
fi
if [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
  echo "setup: installing Python requirements into .venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r requirements.txt
  echo "$want" > "$stamp"
fi

# The qcar package (pyproject.toml, code in scripts/qcar) and its `qcar` command, installed in
# editable mode so that the venv runs this checkout's code; redone when pyproject.toml changes
# or the venv's install points at another checkout.
qcar_stamp="$venv/.qcar-install"
qcar_want="$root $(sha256sum pyproject.toml | cut -d' ' -f1)"
if [ "$(cat "$qcar_stamp" 2>/dev/null || true)" != "$qcar_want" ] || [ ! -x "$venv/bin/qcar" ]; then
  echo "setup: installing the qcar package (editable) into .venv"
  "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e "$root"
  echo "$qcar_want" > "$qcar_stamp"
fi
