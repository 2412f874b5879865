#!/usr/bin/env bash
# The stream load scenarios, side by side in one run (docs/src/performance.md,
# "Streams under load"): each scenario starts its own daemon (the simulated
# hand at 1 kHz) with `handd-load --spawn`, on the same topic set:
#   (a) 1 reading client,
#   (b) 100 reading clients,
#   (c) 100 reading clients + 100 clients that never read, 60 s, RSS over time;
# then prints the p99 ratios against (a). Not part of CI (about 3 minutes of
# two busy cores after the release build).
#
#   scripts/load.sh                      # joints, all fingers, full rate
#   TOPICS=estimate RATE_HZ=100 scripts/load.sh
#   SECONDS_AB=20 SECONDS_C=60 scripts/load.sh
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

topics=${TOPICS:-joints}
secs_ab=${SECONDS_AB:-30}
secs_c=${SECONDS_C:-60}
extra=()
if [[ -n "${RATE_HZ:-}" ]]; then extra+=(--rate-hz "$RATE_HZ"); fi
if [[ -n "${FINGERS:-}" ]]; then extra+=(--fingers "$FINGERS"); fi

echo "== the release build (handd, handd-load: scripts/release-build.sh)"
bin=$(scripts/release-build.sh)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

# One scenario: name, reading clients, stalled clients, seconds. The exit
# status is kept (1 = a message lost or a target missed) and the run goes on.
scenario() {
    local name=$1 clients=$2 stalled=$3 secs=$4 rc=0
    echo "== ($name) $clients reading + $stalled stalled clients, $secs s, topics $topics ${extra[*]:-}"
    "$bin/handd-load" --spawn --handd "$bin/handd" --topics "$topics" "${extra[@]}" \
        --clients "$clients" --stalled "$stalled" --seconds "$secs" \
        --json >"$out/$name.json" || rc=$?
    if [[ $rc -ge 2 ]]; then
        echo "($name) could not run (exit $rc)" >&2
        exit "$rc"
    fi
    jq -r '"   p50 \(.aggregate.latency.p50_ms) ms, p99 \(.aggregate.latency.p99_ms) ms, max \(.aggregate.latency.max_ms) ms; lost \(.aggregate.lost); min rate \([.aggregate.streams[] | select(.finger != null) | .min_hz] | min) Hz; daemon \(.cpu.daemon_cores) cores, handd-load \(.cpu.load_tool_cores) cores; \(if .pass then "PASS" else "FAIL" end)"' "$out/$name.json"
}

start=$(date +%s)
scenario a 1 0 "$secs_ab"
scenario b 100 0 "$secs_ab"
scenario c 100 100 "$secs_c"

echo
echo "== results (topics $topics ${extra[*]:-}; latency = receipt − sample time t)"
jq -rs '
  def f: if . == null then "-" else (. * 1000 | round / 1000 | tostring) end;
  def mib: . / 1024 | . * 10 | round / 10 | tostring;
  (.[0].aggregate.latency.p99_ms) as $p99a |
  ["scenario", "clients", "stalled", "p50 ms", "p99 ms", "max ms", "lost", "min Hz", "RSS growth MiB", "p99 / p99(a)"],
  (.[] | [
    .label, (.aggregate.reading_clients | tostring), (.aggregate.stalled_clients | tostring),
    (.aggregate.latency.p50_ms | f), (.aggregate.latency.p99_ms | f), (.aggregate.latency.max_ms | f),
    (.aggregate.lost | tostring),
    ([.aggregate.streams[] | select(.finger != null) | .min_hz] | min | f),
    (if .rss then (.rss.growth_kib | mib) else "-" end),
    (if $p99a and $p99a > 0 then (.aggregate.latency.p99_ms / $p99a | f) else "-" end)
  ]) | @tsv' \
    <(jq '. + {label: "a"}' "$out/a.json") \
    <(jq '. + {label: "b"}' "$out/b.json") \
    <(jq '. + {label: "c"}' "$out/c.json") | column -t -s $'\t'

echo
echo "== (c) daemon RSS over time (s: MiB), 100 stalled clients"
jq -r '.rss.samples | map("\(.[0] | round)s \(.[1] / 1024 | . * 10 | round / 10)") | _nwise(10) | join(", ")' "$out/c.json"
echo "elapsed $(($(date +%s) - start)) s"

# The targets: no loss with 100 clients, p99 within 2x of 1 client.
jq -es '
  (.[1].aggregate.latency.p99_ms / .[0].aggregate.latency.p99_ms) as $r |
  (.[0].aggregate.lost == 0 and .[1].aggregate.lost == 0 and .[2].aggregate.lost == 0 and $r <= 2)' \
    "$out/a.json" "$out/b.json" "$out/c.json" >/dev/null && echo "targets met" || {
    echo "targets missed"
    exit 1
}
