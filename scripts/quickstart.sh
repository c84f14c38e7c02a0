#!/usr/bin/env bash
# The main job on the built-in sample: set up, build, convert samples/knot.obj to .ivm, check it,
# render a picture of it. Outputs go to out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
mkdir -p out
./build/tool/ivm convert samples/knot.obj -o out/knot.ivm --force --report out/knot-report.json
./build/tool/ivm check out/knot.ivm
./build/tool/ivm inspect out/knot.ivm
./build/tool/ivm render out/knot.ivm -o out/knot.png --force
echo "quickstart: wrote out/knot.ivm and out/knot.png"
