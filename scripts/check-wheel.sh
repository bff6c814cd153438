#!/usr/bin/env bash
# Packaging check (CI): build a wheel from this repository, install it into a fresh virtual
# environment outside the source tree, and run `firesight detect`, `firesight simulate` and
# `firesight gcs serve` from it — schemas, presets, scenarios, models and web assets must come
# from the installed package, never from src/.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
work="$(mktemp -d /tmp/firesight-wheel.XXXXXX)"
trap 'kill "${server:-0}" 2>/dev/null || true; rm -rf "$work"' EXIT
py="${PYTHON:-python3}"
echo "check-wheel: building in $work"
# build from a copy, so setuptools' build/ folder never lands in the working tree
mkdir "$work/src"
tar -C "$repo" --exclude=./.venv --exclude=./.git --exclude=./build --exclude='*.egg-info' \
    -cf - . | tar -C "$work/src" -xf -
"$py" -m pip wheel --quiet --no-deps --wheel-dir "$work/dist" "$work/src"
"$py" -m venv "$work/venv"
"$work/venv/bin/pip" install --quiet "$work"/dist/firesight-*.whl
cd "$work"   # nothing below may see the source tree
bin="$work/venv/bin"
if "$bin/python" -c 'import firesight, sys; sys.exit("/src/firesight" in firesight.__file__)'; then
    :
else
    echo "check-wheel: firesight was imported from the source tree" >&2; exit 1
fi
# 1. detect on a generated clip (every method family that runs on visible frames)
"$bin/python" - <<'PY'
import cv2, numpy as np
from pathlib import Path
from firesight.synth import render_clip
d = Path("clip/frames"); d.mkdir(parents=True)
for k, f in enumerate(render_clip(12).frames):
    cv2.imwrite(str(d / f"{k:04d}.png"), cv2.cvtColor(np.asarray(f), cv2.COLOR_RGB2BGR))
PY
for m in colour visible visible-plus smoke rule:chen learned; do
    "$bin/firesight" detect clip --out "out-$m" --method "$m" --no-video >/dev/null 2>"err.log" || { cat err.log; exit 1; }
    test -s "out-$m/detections.jsonl"
done
"$bin/python" - <<'PY'
import json
from importlib import resources
schema = json.loads((resources.files("firesight") / "schemas/detections.schema.json").read_text())
assert schema["type"] == "object"
rows = [json.loads(line) for line in open("out-visible-plus/detections.jsonl")]
assert len(rows) == 12 and all(set(schema["required"]) <= set(r) for r in rows)
print("check-wheel: detect ok")
PY
# 2. a short simulated mission from a built-in scenario
"$bin/firesight" simulate --scenario lab --out sim --duration 3 --no-video --no-plots >/dev/null
test -s sim/mission.jsonl && echo "check-wheel: simulate ok"
# 3. the ground station serves its dashboard and API
port=$(( 20000 + RANDOM % 20000 ))
"$bin/firesight" gcs serve --db gcs.db --port "$port" >gcs.log 2>&1 &
server=$!
"$bin/python" - "$port" <<'PY'
import sys, time, httpx
base = f"http://127.0.0.1:{sys.argv[1]}"
for _ in range(120):
    try:
        if httpx.get(base + "/api/v1/health", timeout=2).status_code == 200:
            break
    except httpx.HTTPError:
        pass
    time.sleep(0.5)
assert httpx.get(base + "/api/v1/health", timeout=5).status_code == 200
page = httpx.get(base + "/", timeout=5)
assert page.status_code == 200 and "<html" in page.text.lower(), page.status_code
PY
echo "check-wheel: gcs serve ok"
echo "check-wheel: passed"
