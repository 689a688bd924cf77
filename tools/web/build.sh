#!/usr/bin/env bash
# The engine in a browser (docs/web.md): builds the library with Debian's Emscripten
# (WebAssembly SIMD128, one thread) into build-web/, runs the wasm kernels' tests and
# the tiny goldens under Node (the same TEST_P tests as the native build, against the
# scalar references), installs three.js from the npm registry (tools/web/package-lock.json)
# and assembles the static page in build-web/:
#   index.html, app.js, worker.js, imutext_web.js + imutext_web.wasm, three/, data/
# (data/: the trained online model and the held-out sequence the page loads by default).
#   bash tools/web/build.sh          then: python3 -m http.server -d build-web
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
OUT=${IMUTEXT_WEB_BUILD:-$ROOT/build-web}
source "$ROOT/tools/packages.sh"
need_packages cmake ninja-build emscripten googletest libxsimd-dev nlohmann-json3-dev libeigen3-dev nodejs
command -v npm > /dev/null || need_packages npm
# Debian's emcc runs its JS optimiser with the system node, which finds Debian's node
# modules (acorn) only on this path when node is not Debian's own.
export NODE_PATH=/usr/share/nodejs${NODE_PATH:+:$NODE_PATH}
# Emscripten's Node glue fetches the .wasm by fetch() when Node has one (Node 18+),
# which fails on a file path: Node runs the tests without it.
NODE=(node --no-experimental-fetch)

echo "== emcmake ($OUT/cmake)"
emcmake cmake -S "$ROOT" -B "$OUT/cmake" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DIMUTEXT_GTEST_SOURCE=/usr/src/googletest -DIMUTEXT_BUILD_BENCH=OFF -DIMUTEXT_BUILD_PYTHON=OFF > /dev/null
cmake --build "$OUT/cmake" -j"$(nproc)" --target imutext_web imutext_tests

echo "== tests under Node (wasm SIMD128)"
# Every wasm variant of each family (TEST_P against the scalar references), the variant
# tables, every op of a plan on wasm (PlanIsa), the goldens on the fast engine compiled
# for wasm (SessionGolden, Bf16Golden, FastGolden: tiny and base, every traced tensor),
# the plain engine's goldens, the CSV reader (on libcxx_compat.h's from_chars), SPEC §8's
# schedule, §1 preprocessing and the SMPL motion. Left out: anything with 2 threads (the
# web build has one, docs/web.md) or that runs the CLI.
log="$OUT/wasm_tests.log"
TESTS='*wasm*:GemmTable.*:SoftmaxTable.*:Golden.*:All/FastGolden.*threads1*:Recording.Quaternion*'
TESTS+=':Recording.BadRows*:Recording.Bom*:StreamCore.*:Preprocess.*:Smpl.*'
EXCLUDE='-*_t2_wasm:Smpl.ExportCli*'
# Goldens made by tools/reference/make_defaults.sh (command 1's setup): left out when
# absent, since a skipped test fails the step.
for f in tiny_online_default tiny_offline_default tiny_online_bf16w; do
  [[ -f $ROOT/weights/$f.bf16.golden.safetensors ]] || EXCLUDE+=":All/Bf16Golden.*/${f}_t1_wasm"
done
[[ -f $ROOT/weights/tiny_offline_default.golden.safetensors ]] ||
  EXCLUDE+=':All/SessionGolden.*/tiny_offline_default_t1_wasm:Golden.TinyOfflineDefault:All/FastGolden.*/tiny_offline_default_*'
(cd "$OUT/cmake" && "${NODE[@]}" imutext_tests.js --gtest_filter="$TESTS$EXCLUDE") > "$log" 2>&1 || {
  grep -a -E "^\[ +FAILED \]" "$log" || tail -30 "$log" | cut -c1-300
  exit 1
}
grep -E '^\[==========\]|PASSED|SKIPPED' "$log" | tail -4
if grep -q '^\[  SKIPPED \]' "$log"; then
  echo "build.sh: tests were skipped" >&2
  exit 1
fi
# The filter must keep matching what it names (86 with every generated golden present).
passed=$(sed -n 's/^\[  PASSED  \] \([0-9]*\) tests\?\..*/\1/p' "$log")
if ((${passed:-0} < 70)); then
  echo "build.sh: only ${passed:-0} tests ran under Node, expected at least 70" >&2
  exit 1
fi

echo "== the page ($OUT)"
(cd "$ROOT/tools/web" && npm ci --no-audit --no-fund --loglevel=error)
mkdir -p "$OUT/three" "$OUT/data"
cp "$ROOT/tools/web/node_modules/three/build/three.module.js" "$ROOT/tools/web/node_modules/three/build/three.core.js" \
  "$OUT/three/"
cp "$ROOT/tools/web/node_modules/three/examples/jsm/controls/OrbitControls.js" "$OUT/three/"
cp "$ROOT/tools/web/index.html" "$ROOT/tools/web/app.js" "$ROOT/tools/web/worker.js" "$OUT/"
cp "$OUT/cmake/imutext_web.js" "$OUT/cmake/imutext_web.wasm" "$OUT/"
cp "$ROOT/weights/trained_online.safetensors" "$OUT/data/"
cp "$ROOT/weights/heldout/imu.safetensors" "$ROOT/weights/heldout/truth.safetensors" \
  "$ROOT/weights/heldout/labels.json" "$OUT/data/"
echo "built $OUT: python3 -m http.server -d $OUT, then http://127.0.0.1:8000/"
