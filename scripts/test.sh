#!/usr/bin/env bash
# Runs every test: the C++ tests (GoogleTest through ctest) and the Python
# tests (pytest). Sets up what it needs first; safe to run again.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"

ensure_debian_packages
ensure_venv
ensure_python_package
ensure_cpp_build

say "C++ tests: ctest"
ctest --test-dir "$CMAKE_BUILD" --output-on-failure --no-tests=error -j "$(nproc)"

say "Python tests: pytest"
cd "$FREEWRIST_ROOT"
# pytest exits 5 when it collects no test: that is a failure here too.
"$VENV/bin/python" -m pytest "$@"
say "all tests passed"
