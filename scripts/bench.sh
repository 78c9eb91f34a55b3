#!/usr/bin/env bash
# Runs every benchmark (C++ Google Benchmark executables and the Python ones)
# and prints their tables. Figures are for trends: these machines are shared.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"

ensure_debian_packages
ensure_venv
ensure_python_package
ensure_cpp_build

for exe in "$CMAKE_BUILD"/bench/bench_*; do
  [ -x "$exe" ] || continue
  say "C++: $(basename "$exe")"
  "$exe" --benchmark_min_time=0.2
done
for script in "$FREEWRIST_ROOT"/bench/bench_*.py; do
  say "Python: $(basename "$script")"
  "$VENV/bin/python" "$script"
done
