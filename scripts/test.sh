#!/usr/bin/env bash
# The whole test suite: installs what is missing, builds with assertions on (optimised,
# NDEBUG off, libstdc++ assertions) into build-test/, with the TetGen mesher so its tests
# run (these test binaries are AGPL-3 through TetGen and are not distributed), and runs
# every CTest test with the Vulkan validation layers on and Mesa lavapipe forced, so a
# validation message fails.
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/install_deps.sh
cmake -S . -B build-test -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g -D_GLIBCXX_ASSERTIONS" \
  -DKDSM_BUILD_TESTS=ON -DKDSM_BUILD_BENCH=ON -DKDSM_WITH_TETGEN=ON
cmake --build build-test

lvp=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json
[ -f "$lvp" ] || { echo "test: lavapipe ICD $lvp missing (mesa-vulkan-drivers)" >&2; exit 1; }
export VK_DRIVER_FILES=$lvp VK_ICD_FILENAMES=$lvp
export KDSM_VK_VALIDATION=1
cd build-test
ctest --output-on-failure -j2 --timeout 600 "$@"
