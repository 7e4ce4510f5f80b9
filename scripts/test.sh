#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine and passes the tests: installs the packages, builds
# everything (Release, warnings as errors), runs the whole ctest suite, then rebuilds the
# concurrency-sensitive tests under ThreadSanitizer and runs them.
# Real-data tests read ../shared/data (or $CITYPOSE_SHARED_DATA) and skip, saying so, without it.
set -euo pipefail
cd "$(dirname "$0")/.."
JOBS="${JOBS:-$(nproc)}"

bash scripts/install-deps.sh

echo "== build (Release) =="
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
ninja -C build -j"$JOBS"

echo "== tests =="
(cd build && ctest --output-on-failure --timeout 300 -j"$JOBS")

echo "== ThreadSanitizer: tile cache, concurrent pack reads, worker pool, the server =="
cmake -S . -B build-tsan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCITYPOSE_SANITIZE=thread \
  -DCITYPOSE_BUILD_BENCHMARKS=OFF >/dev/null
ninja -C build-tsan -j"$JOBS" map_tile_cache_test map_map_pack_test server_worker_pool_test \
  integration_server_test
# Suppressions are for third-party code only (tests/tsan.supp says why, one by one).
(cd build-tsan && TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$PWD/../tests/tsan.supp" \
   ctest --output-on-failure --timeout 600 \
     -R '^(map/tile_cache_test|map/map_pack_test|server/worker_pool_test|integration/server_test)\.')
