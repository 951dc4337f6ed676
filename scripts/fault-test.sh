#!/usr/bin/env bash
# Faults under load, from one script. A cairn-server on the PostgreSQL store
# (scripts/with-postgres.sh starts one when CAIRN_POSTGRES_URL is unset)
# listens on one end of a veth pair; the load (cairn-load: vehicles
# streaming Localize, mappers ingesting) runs in a network namespace this
# script creates, through a delay proxy (scripts/delay_proxy.py) inside it.
# While the load runs, one fault after another:
#   store_frozen     PostgreSQL SIGSTOPped (a hung database host)
#   partition        iptables DROP between the vehicles' namespace and the server
#   delay            300 ms added each way by the proxy
#   bandwidth        tc tbf: 1 Mbit/s each way
#   vanishing        a second load process SIGKILLed mid-stream
#   disk_full        a second server on SQLite, its tmpfs filled to the last byte
# For each: the status codes clients saw, the seconds from the fault's end
# until each RPC succeeded again, and at the end the acknowledged submaps
# missing from the stores (must be 0). Prints a table and writes
# fault-report.json to the output directory; exit status 1 when an
# acknowledged submap is lost or an RPC did not recover.
#   scripts/fault-test.sh [OUT_DIR]        (root; build/ built)
# Exit status 77 (skipped) without root or network namespaces, unless
# CAIRN_REQUIRE_FAULTS=1. All traffic stays on this machine: loopback and
# the veth pair into the namespace made here; every loop is bounded.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
if [ -z "${CAIRN_POSTGRES_URL:-}" ]; then exec scripts/with-postgres.sh "$0" "$@"; fi
skip() {
  if [ "${CAIRN_REQUIRE_FAULTS:-0}" = 1 ]; then echo "fault-test: FAILED: $*" >&2; exit 1; fi
  echo "fault-test: SKIPPED: $*" >&2
  exit 77
}
[ "$(id -u)" = 0 ] || skip "needs root (network namespaces, iptables, tc)"
for t in ip iptables tc; do command -v $t > /dev/null || skip "$t is not installed"; done
B=${CAIRN_BUILD_DIR:-build}
SERVER=$ROOT/$B/server/cairn-server LOAD=$ROOT/$B/bench/cairn-load
for f in "$SERVER" "$LOAD"; do [ -x "$f" ] || { echo "fault-test: $f is not built (scripts/build.sh)" >&2; exit 1; }; done

OUT=$(realpath -m "${1:-fault-test-out}")
rm -rf "$OUT" && mkdir -p "$OUT"
ID=$$
NS=cairn-fault-$ID
VH=cfh$((ID % 100000)) VN=cfn$((ID % 100000))
NET=10.213.$((ID % 250)) HOST_IP=10.213.$((ID % 250)).1 NS_IP=10.213.$((ID % 250)).2
SCHEMA=fault_$ID
PIDS=()
log() { echo "fault-test: [$(date +%T)] $*" >&2; }
now_ms() { date +%s%3N; }
cleanup() {
  set +e
  [ -n "${CAIRN_POSTGRES_THAW:-}" ] && "$CAIRN_POSTGRES_THAW" > /dev/null 2>&1
  for p in "${PIDS[@]}"; do kill -TERM "$p" 2> /dev/null; done
  sleep 1
  for p in "${PIDS[@]}"; do kill -KILL "$p" 2> /dev/null; done
  ip netns del "$NS" 2> /dev/null
  ip link del "$VH" 2> /dev/null
  umount "$OUT/small" 2> /dev/null
}
trap cleanup EXIT
ip netns add "$NS" || skip "cannot create a network namespace"
ip link add "$VH" type veth peer name "$VN" || skip "cannot create a veth pair"
ip link set "$VN" netns "$NS"
ip addr add "$HOST_IP/30" dev "$VH" && ip link set "$VH" up
ip netns exec "$NS" ip addr add "$NS_IP/30" dev "$VN"
ip netns exec "$NS" ip link set "$VN" up
ip netns exec "$NS" ip link set lo up
IN_NS=(ip netns exec "$NS")

# The server: PostgreSQL store, listening on the veth end (not loopback,
# hence insecure_plaintext: the namespace is this test's own).
wait_port() {  # FILE [SECONDS]
  for _ in $(seq 1 $((${2:-30} * 10))); do [ -s "$1" ] && { cat "$1"; return 0; }; sleep 0.1; done
  return 1
}
"$SERVER" --listen "$HOST_IP:0" --insecure-plaintext true --store "$CAIRN_POSTGRES_URL" --store-schema "$SCHEMA" \
  --store-silence-ms 3000 --port-file "$OUT/server.port" --metrics-listen 127.0.0.1:0 --follow-ms 0 \
  > "$OUT/server.log" 2>&1 &
SERVER_PID=$!
PIDS+=("$SERVER_PID")
PORT=$(wait_port "$OUT/server.port") || { cat "$OUT/server.log" >&2; exit 1; }
METRICS_PORT=$(sed -n 's/.*metrics on http:.* (port \([0-9]*\)).*/\1/p' "$OUT/server.log" | head -1)
open_streams() {
  /usr/bin/python3 - "$METRICS_PORT" << 'EOF'
import sys, urllib.request
for line in urllib.request.urlopen(f"http://127.0.0.1:{sys.argv[1]}/metrics", timeout=5).read().decode().splitlines():
    if line.startswith("cairn_open_streams "):
        print(int(float(line.split()[1])))
EOF
}
log "server pid $SERVER_PID on $HOST_IP:$PORT (metrics 127.0.0.1:$METRICS_PORT), store schema $SCHEMA"

echo 0 > "$OUT/delay_ms"
"${IN_NS[@]}" /usr/bin/python3 scripts/delay_proxy.py --listen 127.0.0.1:7000 --to "$HOST_IP:$PORT" \
  --control "$OUT/delay_ms" > "$OUT/proxy.log" 2>&1 &
PIDS+=("$!")
sleep 1

VEHICLES=${CAIRN_FAULT_VEHICLES:-16} RATE=${CAIRN_FAULT_RATE_HZ:-0.5} MAPPERS=${CAIRN_FAULT_MAPPERS:-2}
DURATION=${CAIRN_FAULT_DURATION_S:-290}
"${IN_NS[@]}" "$LOAD" --server 127.0.0.1:7000 --vehicles "$VEHICLES" --rate-hz "$RATE" --mappers "$MAPPERS" \
  --submaps-per-session 12 --duration-s "$DURATION" --answer-timeout-s 5 --call-timeout-s 15 \
  --events "$OUT/events.csv" --acked "$OUT/acked.txt" --server-pid "$SERVER_PID" > "$OUT/load.txt" 2> "$OUT/load.log" &
LOAD_PID=$!
PIDS+=("$LOAD_PID")
echo "name,start_ms,end_ms,window_ms" > "$OUT/phases.csv"
phase() {  # NAME FAULT_S WINDOW_S START_CMD END_CMD
  local name=$1 fault_s=$2 window_s=$3 start_cmd=$4 end_cmd=$5
  log "$name: on for $fault_s s"
  local t0 && t0=$(now_ms)
  if ! eval "$start_cmd"; then
    # A machine without this fault's tool (no sch_tbf, no tmpfs mounts):
    # the fault is reported skipped, and fails under CAIRN_REQUIRE_FAULTS=1.
    log "$name: SKIPPED: cannot start this fault here"
    echo "$name,$t0,$t0,-1" >> "$OUT/phases.csv"
    return 0
  fi
  sleep "$fault_s"
  eval "$end_cmd"
  local t1 && t1=$(now_ms)
  log "$name: off; watching $window_s s"
  echo "$name,$t0,$t1,$((window_s * 1000))" >> "$OUT/phases.csv"
  sleep "$window_s"
}
log "load: $VEHICLES vehicles at $RATE Hz + $MAPPERS mappers for $DURATION s; 20 s of baseline"
sleep 20
echo "baseline,$(( $(now_ms) - 20000 )),$(now_ms),0" >> "$OUT/phases.csv"
phase store_frozen 15 25 '"$CAIRN_POSTGRES_FREEZE"' '"$CAIRN_POSTGRES_THAW"'
DROP="-p tcp -d $HOST_IP --dport $PORT -j DROP"
DROP_IN="-p tcp -s $HOST_IP --sport $PORT -j DROP"
phase partition 20 40 '"${IN_NS[@]}" iptables -A OUTPUT $DROP && "${IN_NS[@]}" iptables -A INPUT $DROP_IN' \
  '"${IN_NS[@]}" iptables -D OUTPUT $DROP && "${IN_NS[@]}" iptables -D INPUT $DROP_IN'
phase delay 20 10 'echo 300 > "$OUT/delay_ms"' 'echo 0 > "$OUT/delay_ms"'
TBF="root tbf rate 1mbit burst 32kbit latency 400ms"
phase bandwidth 20 25 '"${IN_NS[@]}" tc qdisc add dev $VN $TBF && tc qdisc add dev $VH $TBF' \
  '"${IN_NS[@]}" tc qdisc del dev $VN root && tc qdisc del dev $VH root'
STREAMS_BEFORE=$(open_streams)
vanish_start() {
  "${IN_NS[@]}" "$LOAD" --server 127.0.0.1:7000 --vehicles 24 --rate-hz 2 --mappers 1 --submaps-per-session 40 \
    --duration-s 60 --acked "$OUT/acked-vanished.txt" > "$OUT/load-vanished.txt" 2>&1 &
  VANISH_PID=$!
  PIDS+=("$VANISH_PID")
  sleep 6
  STREAMS_DURING=$(open_streams)
}
phase vanishing 8 20 vanish_start 'kill -KILL $VANISH_PID'
STREAMS_AFTER=$(open_streams)
log "open streams: $STREAMS_BEFORE before, $STREAMS_DURING with the second load, $STREAMS_AFTER after its SIGKILL"
wait "$LOAD_PID" || true
log "load finished: $(grep -c . "$OUT/events.csv") calls"

# Disk full: a second server on SQLite in a 1 GiB tmpfs, ingest through
# loopback while the filesystem is filled to the last byte, then freed. The
# mappers' 75 s write about 400 MB (11k submaps at 35 kB): a smaller disk
# fills up again with acknowledged data after the fault and never recovers.
mkdir -p "$OUT/small"
mount -t tmpfs -o size=1024m tmpfs "$OUT/small" || log "disk_full: no tmpfs mount here; the disk is not filled"
"$SERVER" --listen 127.0.0.1:0 --store "$OUT/small/map.db" --port-file "$OUT/small-server.port" \
  > "$OUT/small-server.log" 2>&1 &
SMALL_PID=$!
PIDS+=("$SMALL_PID")
SPORT=$(wait_port "$OUT/small-server.port") || { cat "$OUT/small-server.log" >&2; exit 1; }
"$LOAD" --server "127.0.0.1:$SPORT" --vehicles 4 --rate-hz 0.5 --mappers 2 --submaps-per-session 12 \
  --duration-s 75 --answer-timeout-s 5 --call-timeout-s 15 --events "$OUT/events-disk.csv" \
  --acked "$OUT/acked-disk.txt" --server-pid "$SMALL_PID" > "$OUT/load-disk.txt" 2> "$OUT/load-disk.log" &
DISK_LOAD=$!
PIDS+=("$DISK_LOAD")
sleep 20
fill() {
  mountpoint -q "$OUT/small" || return 1  # never fill the real disk
  dd if=/dev/zero of="$OUT/small/filler" bs=1M 2> /dev/null || true
}
phase disk_full 20 30 fill 'rm -f "$OUT/small/filler"'
wait "$DISK_LOAD" || true
kill -TERM "$SMALL_PID" && wait "$SMALL_PID" || true

# Acknowledged submaps against what the stores hold.
psql -Atq "$CAIRN_POSTGRES_URL" -c "SELECT id FROM $SCHEMA.submaps" | sort -u > "$OUT/stored.txt"
sqlite3 "$OUT/small/map.db" "SELECT id FROM submaps" | sort -u > "$OUT/stored-disk.txt"
cat "$OUT/acked.txt" "$OUT/acked-vanished.txt" 2> /dev/null | sort -u > "$OUT/acked-all.txt"
sort -u "$OUT/acked-disk.txt" > "$OUT/acked-disk-all.txt"
comm -23 "$OUT/acked-all.txt" "$OUT/stored.txt" > "$OUT/lost.txt"
comm -23 "$OUT/acked-disk-all.txt" "$OUT/stored-disk.txt" >> "$OUT/lost.txt"
log "acknowledged $(wc -l < "$OUT/acked-all.txt") + $(wc -l < "$OUT/acked-disk-all.txt") submaps; lost $(wc -l < "$OUT/lost.txt")"
/usr/bin/python3 scripts/fault_report.py "$OUT" --streams "$STREAMS_BEFORE,$STREAMS_DURING,$STREAMS_AFTER" \
  $([ "${CAIRN_REQUIRE_FAULTS:-0}" = 1 ] && echo --require-all)
