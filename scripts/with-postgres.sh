#!/usr/bin/env bash
# Runs CMD with a throwaway PostgreSQL 15 + PostGIS server on a free
# loopback port, and removes it afterwards:
#   scripts/with-postgres.sh [--standby] CMD [ARGS...]
# CMD sees CAIRN_POSTGRES_URL=postgresql://postgres@127.0.0.1:PORT/cairn (a
# database with PostGIS); with --standby also CAIRN_POSTGRES_STANDBY_URL, a
# hot standby streaming from it (pg_basebackup -R) on another free port. No root service, no fixed port, nothing left
# behind. Installs the packages if missing. Runs as root (initdb then runs as
# the `postgres` user, since PostgreSQL refuses root) or as any other user.
set -euo pipefail
STANDBY=0
if [ "${1:-}" = --standby ]; then STANDBY=1; shift; fi
[ $# -ge 1 ] || { echo "usage: scripts/with-postgres.sh [--standby] CMD [ARGS...]" >&2; exit 2; }
BIN=/usr/lib/postgresql/15/bin
if [ ! -x "$BIN/initdb" ] || [ ! -d /usr/share/postgresql/15/extension ] ||
   ! ls /usr/share/postgresql/15/extension/postgis.control > /dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  echo "with-postgres: installing postgresql-15 and postgresql-15-postgis-3" >&2
  $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
    postgresql-15 postgresql-15-postgis-3 > /dev/null
fi
DIR=$(mktemp -d /tmp/cairn-pg.XXXXXX)
AS=()
if [ "$(id -u)" -eq 0 ]; then
  chown postgres:postgres "$DIR"
  AS=(runuser -u postgres --)
fi
stop() {
  [ -x "$DIR/thaw.sh" ] && "$DIR/thaw.sh" > /dev/null 2>&1 || true
  [ -d "$DIR/standby" ] && "${AS[@]}" "$BIN/pg_ctl" -D "$DIR/standby" -m immediate -w stop > /dev/null 2>&1 || true
  "${AS[@]}" "$BIN/pg_ctl" -D "$DIR/data" -m immediate -w stop > /dev/null 2>&1 || true
  rm -rf "$DIR"
}
trap stop EXIT
PORT=$(/usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
"${AS[@]}" "$BIN/initdb" -D "$DIR/data" -A trust -U postgres --no-sync > "$DIR/initdb.log" 2>&1 ||
  { cat "$DIR/initdb.log" >&2; exit 1; }
# fsync off: a test server, thrown away; the store's own durability is
# PostgreSQL's synchronous_commit, which stays on.
"${AS[@]}" "$BIN/pg_ctl" -D "$DIR/data" -l "$DIR/server.log" -w -t 30 \
  -o "-p $PORT -c listen_addresses=127.0.0.1 -k $DIR -c fsync=off -c max_connections=200" start > /dev/null ||
  { cat "$DIR/server.log" >&2; exit 1; }
"${AS[@]}" "$BIN/psql" -q -h 127.0.0.1 -p "$PORT" -U postgres -d postgres -c "CREATE DATABASE cairn" > /dev/null
"${AS[@]}" "$BIN/psql" -q -h 127.0.0.1 -p "$PORT" -U postgres -d cairn -c "CREATE EXTENSION postgis" > /dev/null
export CAIRN_POSTGRES_URL="postgresql://postgres@127.0.0.1:$PORT/cairn"
# Outage tests (RUN_SERIAL) crash and restart this server with these.
AS_Q=""; [ ${#AS[@]} -gt 0 ] && AS_Q="runuser -u postgres --"
cat > "$DIR/kill.sh" <<KILL
#!/bin/sh
# As a crash: the postmaster and its backends die at once.
exec $AS_Q "$BIN/pg_ctl" -D "$DIR/data" -m immediate -w stop
KILL
cat > "$DIR/start.sh" <<START
#!/bin/sh
exec $AS_Q "$BIN/pg_ctl" -D "$DIR/data" -l "$DIR/server.log" -w -t 30 -o "-p $PORT -c listen_addresses=127.0.0.1 -k $DIR -c fsync=off -c max_connections=200" start
START
# As a hung database host: the postmaster and every backend stop (SIGSTOP)
# and go on (SIGCONT); the kernel still accepts and ACKs connections.
cat > "$DIR/freeze.sh" <<FREEZE
#!/bin/sh
PM=\$(head -1 "$DIR/data/postmaster.pid")
kill -STOP \$PM \$(pgrep -P \$PM)
FREEZE
cat > "$DIR/thaw.sh" <<THAW
#!/bin/sh
PM=\$(head -1 "$DIR/data/postmaster.pid")
kill -CONT \$PM \$(pgrep -P \$PM)
THAW
chmod +x "$DIR/kill.sh" "$DIR/start.sh" "$DIR/freeze.sh" "$DIR/thaw.sh"
export CAIRN_POSTGRES_KILL="$DIR/kill.sh" CAIRN_POSTGRES_START="$DIR/start.sh"
export CAIRN_POSTGRES_FREEZE="$DIR/freeze.sh" CAIRN_POSTGRES_THAW="$DIR/thaw.sh"
if [ "$STANDBY" = 1 ]; then
  SPORT=$(/usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
  "${AS[@]}" "$BIN/pg_basebackup" -D "$DIR/standby" -R --checkpoint=fast -h 127.0.0.1 -p "$PORT" -U postgres > "$DIR/basebackup.log" 2>&1 ||
    { cat "$DIR/basebackup.log" >&2; exit 1; }
  "${AS[@]}" "$BIN/pg_ctl" -D "$DIR/standby" -l "$DIR/standby.log" -w -t 30 \
    -o "-p $SPORT -c listen_addresses=127.0.0.1 -k $DIR -c fsync=off -c max_connections=200 -c hot_standby=on" start > /dev/null ||
    { cat "$DIR/standby.log" >&2; exit 1; }
  export CAIRN_POSTGRES_STANDBY_URL="postgresql://postgres@127.0.0.1:$SPORT/cairn"
  echo "with-postgres: hot standby at $CAIRN_POSTGRES_STANDBY_URL" >&2
fi
export CAIRN_POSTGRES_DIR="$DIR" CAIRN_POSTGRES_BIN="$BIN"
echo "with-postgres: PostgreSQL 15 + PostGIS at $CAIRN_POSTGRES_URL" >&2
rc=0
"$@" || rc=$?
exit $rc
