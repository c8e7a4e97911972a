#!/usr/bin/env bash
# A throwaway PostgreSQL server for the tests (and for trying the shared
# store by hand), in its own data folder, listening on 127.0.0.1 only, with
# one password account (gonio / gonio) that may create databases.
#
#   scripts/pg-test.sh start DIR [PORT]   # prints the URL to put in GONIO_TEST_DATABASE_URL
#   scripts/pg-test.sh restart DIR [SECONDS]  # down for SECONDS (default 0), then up again (tests use it)
#   scripts/pg-test.sh stop DIR
#
# It needs Debian's PostgreSQL binaries (`apt install postgresql`; .ci/run
# installs them); the system's own cluster is not used. PostgreSQL refuses
# to run as root: as root the server runs as the `postgres` account.
set -euo pipefail
cmd=${1:?start, restart or stop}
dir=${2:?data folder}
port=${3:-55432}  # start: the port; restart: the seconds down
bin=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1)
[ -n "$bin" ] || { echo "no PostgreSQL binaries under /usr/lib/postgresql (apt install postgresql)" >&2; exit 1; }
as_owner() {
  if [ "$(id -u)" = 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi
}
case "$cmd" in
  start)
    mkdir -p "$dir"
    dir=$(cd "$dir" && pwd)
    [ "$(id -u)" = 0 ] && chown postgres: "$dir"
    if [ ! -f "$dir/PG_VERSION" ]; then
      pw=$(mktemp)
      echo gonio > "$pw"
      chmod 644 "$pw"
      as_owner "$bin/initdb" -D "$dir" -U gonio --pwfile="$pw" --auth-local=trust --auth-host=scram-sha-256 \
        -E UTF8 --locale=C.UTF-8 > "$dir.initdb.log" 2>&1 || { cat "$dir.initdb.log" >&2; exit 1; }
      rm -f "$pw"
      echo "port = $port" >> "$dir/postgresql.conf"
    fi
    as_owner "$bin/pg_ctl" -D "$dir" -l "$dir/server.log" -w -t 60 \
      -o "-c listen_addresses=127.0.0.1 -k $dir -c fsync=off -c max_connections=400" start > /dev/null
    echo "postgres://gonio:gonio@127.0.0.1:$port"
    ;;
  restart)
    dir=$(cd "$dir" && pwd)
    down=${3:-0}
    as_owner "$bin/pg_ctl" -D "$dir" -w -m fast stop > /dev/null
    sleep "$down"
    as_owner "$bin/pg_ctl" -D "$dir" -l "$dir/server.log" -w -t 60 \
      -o "-c listen_addresses=127.0.0.1 -k $dir -c fsync=off -c max_connections=400" start > /dev/null
    ;;
  stop)
    dir=$(cd "$dir" && pwd)
    as_owner "$bin/pg_ctl" -D "$dir" -w -m fast stop > /dev/null
    ;;
  *) echo "unknown command $cmd" >&2; exit 2 ;;
esac
