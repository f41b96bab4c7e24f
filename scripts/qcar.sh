#!/usr/bin/env bash
# The qcar command of the project's venv (installed by scripts/setup.sh): scripts/qcar.sh COMMAND ...
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
exec "$root/.venv/bin/qcar" "$@"
