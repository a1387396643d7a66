#!/usr/bin/env bash
# Starts the real engines that the PostgreSQL + S3 tests run against, on loopback: a
# PostgreSQL cluster of its own (Debian's `postgresql` binaries, trust auth, fsync off: test
# data only) and moto's S3-compatible server (`pip install 'moto[server]'`). Source it; it
# exports what the tests read:
#   LGSF_TEST_POSTGRES  admin URL; each test creates a database of its own
#   LGSF_TEST_S3        endpoint URL; each test creates a bucket of its own
#   source scripts/test-services.sh && cargo test --workspace --locked
# Stop them with: scripts/test-services.sh stop
set -euo pipefail
dir=${LGSF_TEST_SERVICES_DIR:-/tmp/lgsf-test-services}
pg_port=${LGSF_TEST_PG_PORT:-55432}
s3_port=${LGSF_TEST_S3_PORT:-55900}
pg_bin=$(dirname "$(command -v pg_ctl 2>/dev/null || ls -d /usr/lib/postgresql/*/bin/pg_ctl 2>/dev/null | sort -V | tail -n 1)")
as_pg=()
if [ "$(id -u)" = 0 ]; then as_pg=(runuser -u postgres --); fi

if [ "${1:-start}" = stop ]; then
    "${as_pg[@]}" "$pg_bin/pg_ctl" -D "$dir/pg" stop -m fast >/dev/null 2>&1 || true
    [ -f "$dir/moto.pid" ] && kill "$(cat "$dir/moto.pid")" 2>/dev/null || true
    return 0 2>/dev/null || exit 0
fi

mkdir -p "$dir"
if [ "$(id -u)" = 0 ]; then chown postgres "$dir"; fi
if [ ! -f "$dir/pg/PG_VERSION" ]; then
    "${as_pg[@]}" "$pg_bin/initdb" -D "$dir/pg" -A trust -U lgsf >"$dir/initdb.log"
fi
if ! "${as_pg[@]}" "$pg_bin/pg_ctl" -D "$dir/pg" status >/dev/null 2>&1; then
    "${as_pg[@]}" "$pg_bin/pg_ctl" -D "$dir/pg" -l "$dir/pg.log" -w start \
        -o "-p $pg_port -k $dir -c listen_addresses=127.0.0.1 -c max_connections=400 -c fsync=off -c synchronous_commit=off" >/dev/null
fi
if ! curl -fs "http://127.0.0.1:$s3_port/" >/dev/null 2>&1; then
    nohup python3 -m moto.server -H 127.0.0.1 -p "$s3_port" >"$dir/moto.log" 2>&1 &
    echo $! >"$dir/moto.pid"
    for _ in $(seq 100); do curl -fs "http://127.0.0.1:$s3_port/" >/dev/null 2>&1 && break; sleep 0.1; done
fi
export LGSF_TEST_POSTGRES="postgres://lgsf@127.0.0.1:$pg_port/postgres"
export LGSF_TEST_S3="http://127.0.0.1:$s3_port"
echo "PostgreSQL at $LGSF_TEST_POSTGRES, S3 (moto) at $LGSF_TEST_S3" >&2
