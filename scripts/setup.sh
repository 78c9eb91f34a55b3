#!/usr/bin/env bash
# Idempotent set-up shared by the README's two commands. Sourced, not run.
#   - Debian packages (installed when root; otherwise the exact command is printed)
#   - the virtual environment .venv with requirements-dev.txt
#   - the Python package (freewrist + its C++ extension), rebuilt when a source changed
#   - the C++ build in build/cmake (library, tests, benchmarks, freewrist-rt)
# Every step says what it does and skips itself when already done.
set -euo pipefail

FREEWRIST_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$FREEWRIST_ROOT/.venv"
CMAKE_BUILD="$FREEWRIST_ROOT/build/cmake"
STAMPS="$FREEWRIST_ROOT/build/stamps"
PYTHON_FOR_VENV="${FREEWRIST_PYTHON:-python3}"

DEBIAN_PACKAGES=(
  g++ cmake ninja-build pkg-config
  libeigen3-dev liborocos-kdl-dev libgtest-dev libbenchmark-dev libcpptoml-dev
  libcli11-dev nlohmann-json3-dev
  valgrind
  liburdfdom-tools
  colcon python3-colcon-core python3-colcon-cmake python3-colcon-ros python3-colcon-test-result
  python3-colcon-library-path python3-colcon-package-selection python3-colcon-parallel-executor
)

say() { printf '==> %s\n' "$*"; }

ensure_debian_packages() {
  local missing=() p
  for p in "${DEBIAN_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -eq 0 ]; then
    say "Debian packages: all present"
    return
  fi
  if [ "$(id -u)" -eq 0 ]; then
    say "Debian packages: installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  else
    echo "error: missing Debian packages: ${missing[*]}" >&2
    echo "run: sudo apt-get install -y --no-install-recommends ${missing[*]}" >&2
    exit 1
  fi
}

# A hash of the files that go into a build, to skip rebuilding what did not change.
source_hash() {
  (cd "$FREEWRIST_ROOT" && find "$@" -type f \( -name '*.cpp' -o -name '*.hpp' -o -name '*.py' -o -name '*.txt' \
     -o -name '*.cmake' -o -name '*.in' -o -name '*.toml' -o -name '*.xml' \) -print0 2>/dev/null \
   | sort -z | xargs -0 sha1sum | sha1sum | cut -d' ' -f1)
}

ensure_venv() {
  if [ ! -x "$VENV/bin/python" ]; then
    say "virtual environment: creating $VENV"
    if ! "$PYTHON_FOR_VENV" -m venv "$VENV" 2>/dev/null; then
      if [ "$(id -u)" -eq 0 ]; then
        apt-get install -y -qq --no-install-recommends python3-venv >/dev/null
        rm -rf "$VENV"; "$PYTHON_FOR_VENV" -m venv "$VENV"
      else
        echo "error: '$PYTHON_FOR_VENV -m venv' failed; install python3-venv" >&2; exit 1
      fi
    fi
  fi
  mkdir -p "$STAMPS"
  local want; want="$(sha1sum "$FREEWRIST_ROOT/requirements-dev.txt" | cut -d' ' -f1)"
  if [ "$(cat "$STAMPS/requirements" 2>/dev/null)" != "$want" ]; then
    say "virtual environment: installing requirements-dev.txt"
    "$VENV/bin/python" -m pip install -q --upgrade pip >/dev/null
    "$VENV/bin/python" -m pip install -q -r "$FREEWRIST_ROOT/requirements-dev.txt"
    echo "$want" > "$STAMPS/requirements"
  else
    say "virtual environment: up to date"
  fi
  export VIRTUAL_ENV="$VENV"
  export PATH="$VENV/bin:$PATH"
}

ensure_python_package() {
  local want; want="$(source_hash CMakeLists.txt pyproject.toml cmake include src bindings python)"
  if [ "$(cat "$STAMPS/python-package" 2>/dev/null)" != "$want" ] || ! "$VENV/bin/python" -c 'import freewrist' 2>/dev/null; then
    say "Python package: building and installing freewrist (pip install .)"
    (cd "$FREEWRIST_ROOT" && "$VENV/bin/python" -m pip install -q --no-build-isolation --no-deps .)
    echo "$want" > "$STAMPS/python-package"
  else
    say "Python package: up to date"
  fi
}

ensure_cpp_build() {
  say "C++ build: configuring and building $CMAKE_BUILD"
  cmake -S "$FREEWRIST_ROOT" -B "$CMAKE_BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release \
    -DFREEWRIST_BUILD_TESTS=ON -DFREEWRIST_BUILD_BENCHMARKS=ON -DFREEWRIST_WARNINGS_AS_ERRORS=ON >/dev/null
  cmake --build "$CMAKE_BUILD" -j "$(nproc)"
}
