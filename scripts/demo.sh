#!/usr/bin/env bash
# The main job: every study of the paper on the built-in default scenarios
# (the torque loop, stability, reconstruction, targeting, closed loop, Monte
# Carlo), written as one report in out/report/REPORT.md with its figures.
# Sets up what it needs first; safe to run again. Extra arguments go to
# `freewrist report` (e.g. --patients 40).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"

ensure_debian_packages
ensure_venv
ensure_python_package

say "running: freewrist report $*"
cd "$FREEWRIST_ROOT"
"$VENV/bin/freewrist" report "$@"
