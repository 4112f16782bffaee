#!/usr/bin/env bash
# Run the test suite (and the linter), setting the machine up first if needed.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL="${MUJOCO_GL:-egl}"
.venv/bin/ruff check src tests
exec .venv/bin/python -m pytest -q -n 2 "$@"
