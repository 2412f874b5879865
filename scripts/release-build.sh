#!/usr/bin/env bash
# The one release build every step after the unit tests uses (the soak, the
# load smoke, the numpy and cantools checks, the live-daemon scripts and the
# kernel lane): every binary and example with all features, in one cargo
# invocation (the workspace: the daemon and crates/handd-tools), so that
# they share one build of the library (built apart, the
# binaries would resolve other dependency features and build it again).
# Prints the directory of the binaries.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked --workspace --all-features --bins --examples >&2
echo "$(cd "${CARGO_TARGET_DIR:-target}/release" && pwd)"
