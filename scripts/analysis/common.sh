# Sourced by the analysis scripts, bench-estimate.sh and two-mic-hard.sh: from the repo root,
# builds the release `propsonar` into $BIN and makes a scratch directory $WORK removed on exit.
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
cargo build --release --quiet -p propsonar
BIN="${CARGO_TARGET_DIR:-target}/release/propsonar"
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
