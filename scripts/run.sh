#!/usr/bin/env bash
# Run a vendemmia command, setting the machine up first if needed.
#   bash scripts/run.sh bench control
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL="${MUJOCO_GL:-egl}"
exec .venv/bin/vendemmia "$@"
