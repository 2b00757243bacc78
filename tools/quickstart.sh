#!/usr/bin/env bash
# biosph quick start: installs the Debian packages that are missing, builds Release, then
#   main  runs the main job: the paper's example 3.1 (tools/cases/example_3_1_block_in_couette.toml,
#         12-35 minutes on 2 cores, docs/fsi.md) to HDF5/XDMF snapshots, a monitor CSV with the block's tip
#         displacement and three PNGs (Figs. 5 and 6, the tip in time) under out/example_3_1
#   test  runs every test (format check, the CTest suite, and the kernel tests of a second
#         build without -march=native)
# Usage: bash tools/quickstart.sh main|test        (as root, or with sudo available)
set -euo pipefail

mode=${1:-}
case "$mode" in
  main | test) ;;
  *)
    echo "usage: bash tools/quickstart.sh main|test" >&2
    exit 2
    ;;
esac

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build=${BIOSPH_BUILD_DIR:-$root/build}
jobs=$(nproc)

# Everything the project builds with or runs, from Debian 12 (TOOLCHAIN.md lists versions).
packages=(cmake g++ ninja-build pkg-config clang-format ccache
  libeigen3-dev libtbb-dev libxsimd-dev libhdf5-dev libbenchmark-dev doctest-dev
  libtomlplusplus-dev libcli11-dev libfmt-dev libspdlog-dev libcgal-dev
  python3 python3-matplotlib python3-h5py python3-numpy)

install_missing() {
  local missing=() p
  for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  echo "== installing: ${missing[*]}"
  local sudo=""
  [ "$(id -u)" -ne 0 ] && sudo=sudo
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

configure_and_build() { # build-dir, extra cmake options...
  local dir=$1
  shift
  local launcher=()
  command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
  cmake -S "$root" -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release "${launcher[@]}" "$@" >/dev/null
  cmake --build "$dir" -j "$jobs"
}

install_missing

if [ "$mode" = main ]; then
  echo "== building biosph (Release) in $build"
  configure_and_build "$build"
  out=${BIOSPH_OUT:-$root/out/example_3_1}
  echo "== main job: the paper's example 3.1, a biofilm block in a Couette flow (results in $out)"
  "$build/tools/biosph" run "$root/tools/cases/example_3_1_block_in_couette.toml" --out "$out"
  # Debian's own python3 (TOOLCHAIN.md: the python3 first on PATH may not be Debian's).
  plot=(/usr/bin/python3 "$root/tools/plot/biosph_plot.py")
  settled=$(ls "$out"/snapshots/*.h5 | sed -n 2p) # t = 0.01 s: the end of the settle phase
  last=$(ls "$out"/snapshots/*.h5 | tail -n 1)
  "${plot[@]}" hydrostatic "$settled" --rho 1000 --g 9.81 --depth 3e-4 --cut-x 3.015e-4 \
    -o "$out/fig5_hydrostatic_pressure.png"
  "${plot[@]}" flow "$last" -o "$out/fig6_deformed_block.png"
  "${plot[@]}" monitor "$out/example_3_1_monitor.csv" \
    --columns tip_displacement_x,tip_displacement_y,tip_speed -o "$out/tip_displacement.png"
  echo "== wrote $out/example_3_1.xdmf (open it in ParaView), the monitor CSV and three PNGs:"
  ls "$out"/*.png
  exit 0
fi

echo "== format check (clang-format, .clang-format at the root)"
mapfile -t sources < <(cd "$root" && git ls-files '*.hpp' '*.cpp' 2>/dev/null || true)
if [ ${#sources[@]} -gt 0 ]; then
  (cd "$root" && clang-format --dry-run -Werror "${sources[@]}")
fi

echo "== building biosph (Release, warnings are errors) in $build"
configure_and_build "$build" -DBIOSPH_WERROR=ON
echo "== test suite"
(cd "$build" && ctest -j "$jobs" --output-on-failure)

portable=${build}-portable
echo "== kernel tests without -march=native (BIOSPH_NATIVE=OFF) in $portable"
configure_and_build "$portable" -DBIOSPH_NATIVE=OFF -DBIOSPH_WERROR=ON -DBIOSPH_BUILD_BENCH=OFF
(cd "$portable" && ctest -j "$jobs" --output-on-failure -L kernels)
