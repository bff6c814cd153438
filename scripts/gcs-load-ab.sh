#!/usr/bin/env bash
# Ground-station load A/B (issue 15's target: 50 UAVs × 10,000 alarms, none lost or duplicated,
# p95 upload ≤ 300 ms): `firesight gcs serve` + `firesight gcs load` (50 UAV clients, each with
# its own outbox, connection and bound uav token) on a fresh database per run, for the code of
# this working tree ("after") and of commit BEFORE ("before"), interleaved after, before, after,
# before, … so that both see the same machine. One line per run: the load report, the server's
# CPU seconds (ps) and the load generator's (user+sys).
#
#   scripts/gcs-load-ab.sh BEFORE [RUNS=3] [MODE=free] [ALARMS=10000]
#   MODE: free (no pinning) | pin (server on CPU 1, load generator on CPU 0) | one (both on CPU 1)
#   e.g.  scripts/gcs-load-ab.sh 1a30dca 3 free
#   after only:  scripts/gcs-load-ab.sh - 3 free
set -uo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
die() { echo "gcs-load-ab: $*" >&2; exit 1; }
before="${1:?usage: $0 BEFORE_COMMIT|- [RUNS] [MODE] [ALARMS]}"
runs="${2:-3}"; mode="${3:-free}"; alarms="${4:-10000}"
py="${PYTHON:-$repo/.venv/bin/python}"
work="$(mktemp -d /tmp/gcs-load-ab.XXXXXX)"
server=
trap '[ -n "$server" ] && kill "$server" 2>/dev/null; rm -rf "$work"' EXIT
if [ "$before" != "-" ]; then
    mkdir "$work/before"
    git -C "$repo" archive "$before" src | tar -x -C "$work/before" || die "no commit $before"
fi
case "$mode" in
    pin) spin=(taskset -c 1); lpin=(taskset -c 0) ;;
    one) spin=(taskset -c 1); lpin=(taskset -c 1) ;;
    free) spin=(); lpin=() ;;
    *) echo "MODE must be free, pin or one" >&2; exit 2 ;;
esac
free_port() { "$py" -c "import socket; s = socket.socket(); s.bind(('127.0.0.1', 0)); print(s.getsockname()[1])"; }

one_run() {  # one_run LABEL SRC_DIR
    local d="$work/run"; rm -rf "$d"; mkdir "$d"
    local cli=(-c "import sys; from firesight.cli import main; sys.exit(main())")
    local port; port=$(free_port)
    PYTHONPATH="$2" ${spin[@]+"${spin[@]}"} "$py" "${cli[@]}" gcs serve --db "$d/load.db" \
        --port "$port" --tiles none 2>"$d/serve.log" &
    server=$!
    for _ in $(seq 150); do
        curl -s -o /dev/null "http://127.0.0.1:$port/api/v1/health" && break; sleep 0.2
    done
    kill -0 "$server" 2>/dev/null || { echo "$1: server did not start:"; cat "$d/serve.log"; return; }
    local load0; load0=$(cut -d' ' -f1 /proc/loadavg)
    local out
    out=$(PYTHONPATH="$2" ${lpin[@]+"${lpin[@]}"} /usr/bin/time -f "loadgen CPU %U+%S s" \
        "$py" "${cli[@]}" gcs load --url "http://127.0.0.1:$port" --db "$d/load.db" \
        --uavs 50 --alarms "$alarms" --outbox-dir "$d/boxes" 2>&1 | grep -E "UAVs|CPU" |
        tr '\n' ' ')
    local rc=${PIPESTATUS[0]}
    [ "$rc" = 0 ] || out="$out (gcs load exit status $rc: not all delivered)"
    local cpu; cpu=$(ps -o times= -p "$server" | tr -d ' ')
    [ -n "$cpu" ] || { cpu="?"; echo "$1: the server died:"; tail -5 "$d/serve.log"; }
    kill "$server"; wait "$server" 2>/dev/null || true; server=
    echo "$(date -u +%H:%M:%S) $1 mode=$mode load-avg=$load0 server CPU ${cpu} s; $out"
}

for i in $(seq "$runs"); do
    one_run after "$repo/src"
    if [ "$before" != "-" ]; then one_run "before($before)" "$work/before/src"; fi
done
