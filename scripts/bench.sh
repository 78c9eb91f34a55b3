#!/usr/bin/env bash
# Runs every benchmark and prints ONE table (bench/report.py): the C++ Google
# Benchmark executables and the Python side (bindings, batch calls, the NumPy
# and Pinocchio references), every ratio measured in the same run, with the
# targets (docs/benchmarks.md) and whether each is met. Figures are for trends: these
# machines are shared. Extra arguments go to bench/report.py (e.g. --quick,
# --json FILE, --markdown FILE).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup.sh"

ensure_debian_packages
ensure_venv
ensure_python_package
ensure_cpp_build

# Pinocchio in C++ (bench_pinocchio): the header-only library of the `pin`
# wheel (requirements-dev.txt), a comparator only, never linked by the library.
if prefix=$("$VENV/bin/python" -c 'import pinocchio; p = pinocchio.__file__; print(p[:p.index("cmeel.prefix") + len("cmeel.prefix")])' 2>/dev/null); then
  say "C++ build: bench_pinocchio against $prefix"
  cmake -S "$FREEWRIST_ROOT" -B "$CMAKE_BUILD" -DFREEWRIST_PINOCCHIO_PREFIX="$prefix" >/dev/null
  cmake --build "$CMAKE_BUILD" --target bench_pinocchio -j "$(nproc)"
else
  say "Pinocchio (pip install pin) is not in $VENV: its columns will read n/a"
fi

say "benchmarks: bench/report.py"
"$VENV/bin/python" "$FREEWRIST_ROOT/bench/report.py" --build "$CMAKE_BUILD" "$@"
