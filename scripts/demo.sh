#!/usr/bin/env bash
# The main job: a simulated session on the built-in default scenario, with a
# printed summary. Sets up what it needs first; safe to run again.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"

ensure_debian_packages
ensure_venv
ensure_python_package

say "running: freewrist demo $*"
cd "$FREEWRIST_ROOT"
"$VENV/bin/freewrist" demo "$@"
