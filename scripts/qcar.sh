#!/usr/bin/env bash
# The qcar command line (scripts/qcar) with the project's venv: scripts/qcar.sh COMMAND ...
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
PYTHONPATH="$root/scripts${PYTHONPATH:+:$PYTHONPATH}" exec "$root/.venv/bin/python" -m qcar "$@"
