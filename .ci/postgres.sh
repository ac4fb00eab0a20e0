#!/usr/bin/env bash
# Install (if missing) and start a local PostgreSQL server with a role and a database for the sweep
# tests' many-machine storage (tests/test_sweep_postgres.py), idempotently; prints the URL to use.
#   url=$(bash .ci/postgres.sh) && export FLLWR_POSTGRES_URL="$url"
# Needs root for apt-get and for starting the Debian cluster; exits non-zero if no server can be had.
set -euo pipefail
ROLE=fllwr PASSWORD=fllwr DB=fllwr_test PORT=5432
if ! compgen -G "/usr/lib/postgresql/*/bin/pg_ctl" >/dev/null; then
    [ "$(id -u)" = 0 ] || { echo "postgres.sh: PostgreSQL is not installed and this is not root" >&2; exit 1; }
    echo "postgres.sh: installing PostgreSQL (apt-get)" >&2
    apt-get update -qq >&2
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >&2
fi
version=$(ls /usr/lib/postgresql | sort -V | tail -n 1)
if ! pg_lsclusters -h 2>/dev/null | awk '{print $1, $2}' | grep -qx "$version main"; then
    pg_createcluster --port "$PORT" "$version" main >&2
fi
port=$(pg_lsclusters -h | awk -v v="$version" '$1 == v && $2 == "main" {print $3}')
if ! pg_lsclusters -h | awk -v v="$version" '$1 == v && $2 == "main" {print $4}' | grep -q online; then
    pg_ctlcluster "$version" main start >&2
fi
as_postgres() { if [ "$(id -u)" = 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi; }
psql_q() { as_postgres psql -p "$port" -v ON_ERROR_STOP=1 -tAq "$@"; }
if [ "$(psql_q -c "SELECT 1 FROM pg_roles WHERE rolname = '$ROLE'")" != 1 ]; then
    psql_q -c "CREATE ROLE $ROLE LOGIN PASSWORD '$PASSWORD'" >&2
fi
if [ "$(psql_q -c "SELECT 1 FROM pg_database WHERE datname = '$DB'")" != 1 ]; then
    psql_q -c "CREATE DATABASE $DB OWNER $ROLE" >&2
fi
echo "postgresql://$ROLE:$PASSWORD@127.0.0.1:$port/$DB"
