#!/usr/bin/env bash
# Set up (idempotent) and run the whole test suite. This is the README's test command
# and what CI runs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/system_deps.sh
export MUJOCO_GL="${MUJOCO_GL:-egl}"
export PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-egl}"
# Both cores (pytest-xdist): each test file runs whole on one worker, so its module
# fixtures are built once. PYTEST_WORKERS=0 runs everything in this one process.
.venv/bin/python -m pytest -n "${PYTEST_WORKERS:-2}" --dist loadfile "$@"
