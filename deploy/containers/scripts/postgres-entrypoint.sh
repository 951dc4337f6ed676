#!/bin/sh
# First start: a cluster with scram-sha-256 over the network, the cairn role
# and database, PostGIS. Every start: PostgreSQL in the foreground (PID 1,
# SIGINT = fast shutdown).
set -eu
if [ ! -s "$PGDATA/PG_VERSION" ]; then
  if [ -n "${CAIRN_DB_PASSWORD_FILE:-}" ]; then CAIRN_DB_PASSWORD=$(cat "$CAIRN_DB_PASSWORD_FILE"); fi
  if [ -z "${CAIRN_DB_PASSWORD:-}" ]; then
    echo "postgres-entrypoint: set CAIRN_DB_PASSWORD (or CAIRN_DB_PASSWORD_FILE) for the cairn role" >&2
    exit 2
  fi
  initdb -D "$PGDATA" -U postgres --auth-local=peer --auth-host=scram-sha-256 --encoding=UTF8 > /tmp/initdb.log 2>&1 ||
    { cat /tmp/initdb.log >&2; exit 1; }
  cat >> "$PGDATA/pg_hba.conf" <<HBA
host all all 0.0.0.0/0 scram-sha-256
host all all ::/0 scram-sha-256
host replication all 0.0.0.0/0 scram-sha-256
HBA
  pg_ctl -D "$PGDATA" -w -o "-c listen_addresses='' -k /tmp" start > /tmp/setup.log
  psql -v ON_ERROR_STOP=1 -q -h /tmp -U postgres -d postgres \
    -v pw="$CAIRN_DB_PASSWORD" <<SQL
CREATE ROLE cairn LOGIN REPLICATION PASSWORD :'pw';
CREATE DATABASE cairn OWNER cairn;
\c cairn
CREATE EXTENSION postgis;
SQL
  pg_ctl -D "$PGDATA" -w -m fast stop > /dev/null
  echo "postgres-entrypoint: created the cluster, role cairn and database cairn with PostGIS"
fi
exec postgres -D "$PGDATA" -c listen_addresses='*' -k /tmp
