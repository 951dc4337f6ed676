#!/bin/sh
# The containerized integration test's client, against two cairn-server
# containers on one PostgreSQL map (CAIRN_SERVER_A, CAIRN_SERVER_B: HOST:PORT):
#  1. simulate a mapping drive and a revisit (cairn-sim, fixed seeds);
#  2. ingest and commit the drive through A;
#  3. localize the revisit against A and against B (B serves A's commit);
#  4. fetch a region from B;
#  5. print PHASE-1-DONE, wait for A to go away (the test kills it);
#  6. with the list A,B: localize again and ingest a second session (the
#     client fails over to B), and check B holds both sessions.
# Exit status 0 only if every step held.
set -eu
A=${CAIRN_SERVER_A:?set CAIRN_SERVER_A=HOST:PORT}
B=${CAIRN_SERVER_B:?set CAIRN_SERVER_B=HOST:PORT}
MIN_RECALL=${CAIRN_MIN_RECALL:-0.8}
W=$(mktemp -d)
step() { echo "client-scenario: $*"; }
fail() { echo "client-scenario: FAILED: $*" >&2; exit 1; }

step "waiting for $A and $B to serve"
cairn --server "$A" health --wait-s 300 || fail "$A never became SERVING"
cairn --server "$B" health --wait-s 300 || fail "$B never became SERVING"

step "simulating a 400 m mapping drive and a revisit"
cairn-sim generate --generate-route 400 --seed 11 --session-index 0 --preset hdl64 --every-m 1 --out "$W/drive" > "$W/sim.log"
cairn-sim generate --generate-route 400 --seed 11 --session-index 1 --preset hdl64 --every-m 10 --out "$W/revisit" >> "$W/sim.log"
cairn-sim generate --generate-route 400 --seed 11 --session-index 2 --preset hdl64 --every-m 1 --max-distance-m 120 \
  --out "$W/drive2" >> "$W/sim.log"

step "ingesting the drive through $A"
cairn --server "$A" ingest "$W/drive" --session drive-1 --sensor HDL-64E || fail "ingest through $A"

recall() {  # recall SERVER_LIST LABEL
  cairn --server "$1" localize "$W/revisit" > "$W/localize-$2.log" || { cat "$W/localize-$2.log"; fail "localize ($2)"; }
  r=$(sed -n 's/^Recall@1 ([0-9]* m): \([0-9.]*\).*/\1/p' "$W/localize-$2.log")
  [ -n "$r" ] || { cat "$W/localize-$2.log"; fail "no Recall@1 line ($2)"; }
  grep '^Recall@1\|^median' "$W/localize-$2.log" | sed "s/^/client-scenario: [$2] /"
  awk -v r="$r" -v m="$MIN_RECALL" 'BEGIN { exit !(r >= m) }' || fail "Recall@1 $r < $MIN_RECALL ($2)"
}
recall "$A" "server A"
recall "$B" "server B"

step "fetching the region around the start from $B"
cairn --server "$B" fetch --around 0,0 --radius 60 --out "$W/region" || fail "fetch from $B"
n=$(ls "$W/region" | wc -l)
[ "$n" -gt 0 ] || fail "fetch wrote no submaps"
step "fetched $n submaps"

step "PHASE-1-DONE: kill $A now"
i=0
while cairn --server "$A" --deadline-s 2 health > /dev/null 2>&1; do
  i=$((i + 1)); [ $i -lt 300 ] || fail "$A is still serving after 300 s"
  sleep 1
done
step "$A is gone; going on with $A,$B"
recall "$A,$B" "after failover"
cairn --server "$A,$B" ingest "$W/drive2" --session drive-2 --sensor HDL-64E || fail "ingest after failover"
cairn --server "$B" sessions > "$W/sessions.log"
cat "$W/sessions.log"
grep -q '^drive-1 *committed' "$W/sessions.log" || fail "drive-1 not committed on $B"
grep -q '^drive-2 *committed' "$W/sessions.log" || fail "drive-2 not committed on $B"
step "PASSED"
