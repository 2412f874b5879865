# Sourced by the scripts that test a live daemon: start_handd [ARGS...]
# builds handd, starts it on a free loopback port (--listen 127.0.0.1:0,
# or $handd_listen)
# with a fresh data directory, waits for its "handd listening on" line and
# sets $handd_url and $handd_pid. The EXIT trap stops that process (by its
# PID) and removes the directory; stop_handd does the same at once (and
# forgets the PID), so that a script can start another; handd_alive fails
# the script, with the daemon's log, if it has exited. HANDD_BIN names a
# binary to run instead of building one.
handd_bin() {
    echo "${HANDD_BIN:-${CARGO_TARGET_DIR:-$root/target}/debug/handd}"
}

stop_handd() {
    if [ -n "${handd_pid:-}" ]; then
        kill "$handd_pid" 2>/dev/null || true
        wait "$handd_pid" 2>/dev/null || true
        handd_pid=
    fi
    [ -n "${handd_dir:-}" ] && rm -rf "$handd_dir"
    handd_dir=
    return 0
}

handd_alive() {
    kill -0 "$handd_pid" 2>/dev/null && return 0
    echo "$(basename "$0"): handd died; its log:" >&2
    cat "$handd_dir/stderr" >&2
    exit 1
}

start_handd() {
    [ -n "${HANDD_BIN:-}" ] || cargo build -q --locked --all-features --bin handd
    handd_dir=$(mktemp -d)
    trap stop_handd EXIT
    # The file exists before the daemon starts: the wait below reads it at
    # once, and the background redirect may not have opened it yet.
    : >"$handd_dir/stdout"
    "$(handd_bin)" --listen "${handd_listen:-127.0.0.1:0}" --data-dir "$handd_dir/data" "$@" \
        >"$handd_dir/stdout" 2>"$handd_dir/stderr" &
    handd_pid=$!
    handd_url=
    for _ in $(seq 1 150); do
        handd_url=$(sed -n 's/^handd listening on //p' "$handd_dir/stdout")
        [ -n "$handd_url" ] && break
        kill -0 "$handd_pid" 2>/dev/null || break
        sleep 0.1
    done
    if [ -z "$handd_url" ]; then
        echo "handd did not start:" >&2
        cat "$handd_dir/stderr" >&2
        return 1
    fi
    echo "handd at $handd_url (pid $handd_pid)"
}
