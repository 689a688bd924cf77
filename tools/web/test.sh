#!/usr/bin/env bash
# The page in a real browser (docs/web.md): serves build-web/ (tools/web/build.sh) on
# 127.0.0.1, loads the page in Debian's Chromium, headless, driven by puppeteer-core
# (tools/web/test.mjs), streams the held-out sequence through the trained online model
# as fast as it goes, and compares every pose the page got (head.out, rotmat) with the
# native engine's `imutext run --isa scalar` on the same input; saves a screenshot.
# Last line: web_vs_native_rel=<x> window_ms=<y> screenshot=<path>
#   bash tools/web/build.sh && bash tools/web/test.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
OUT=${IMUTEXT_WEB_BUILD:-$ROOT/build-web}
CLI=${IMUTEXT_CLI:-$ROOT/build/imutext}
source "$ROOT/tools/packages.sh"
need_packages chromium nodejs python3
[[ -f $OUT/imutext_web.wasm && -d $ROOT/tools/web/node_modules/puppeteer-core ]] ||
  { echo "test.sh: no $OUT/imutext_web.wasm: run bash tools/web/build.sh first" >&2; exit 1; }
[[ -x $CLI ]] || { echo "test.sh: no $CLI: run bash tools/quickstart.sh first" >&2; exit 1; }

echo "== native: imutext run --isa scalar"
W=$ROOT/weights
"$CLI" run --weights "$W/trained_online.safetensors" --input "$W/heldout/imu.safetensors" --calibrate-tpose 1 \
  --mode stream --isa scalar --threads 1 --output "$OUT/native_poses.safetensors" | tail -2

# A recording with a bad field: the page must refuse it with the CLI's own message.
printf 'frame,sensor,qw,qx,qy,qz,ax,ay,az\n0,0,1,0,0,0,0,0,x\n' > "$OUT/bad_recording.csv"
(cd "$OUT" && ! "$CLI" run --weights "$W/trained_online.safetensors" --input bad_recording.csv \
  --output /dev/null 2> bad_recording.err > /dev/null)

# A free port: bound by the server itself (port 0), then read back from its log.
log=$OUT/http.log
python3 -u -m http.server 0 --bind 127.0.0.1 -d "$OUT" > "$log" 2>&1 &
server=$!
trap 'kill $server 2> /dev/null || true' EXIT
port=
for _ in $(seq 50); do
  port=$(sed -n 's/.*port \([0-9]*\).*/\1/p' "$log" | head -1)
  [[ -n $port ]] && break
  sleep 0.1
done
[[ -n $port ]] || { echo "test.sh: the http server did not start" >&2; cat "$log" >&2; exit 1; }

echo "== Chromium (headless) on http://127.0.0.1:$port/"
node "$ROOT/tools/web/test.mjs" --url "http://127.0.0.1:$port/?pace=fast" --chromium "$(command -v chromium)" \
  --native "$OUT/native_poses.safetensors" --screenshot "$OUT/screenshot.png" \
  --bad-csv "$OUT/bad_recording.csv" --bad-csv-error "$OUT/bad_recording.err"
