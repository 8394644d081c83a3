# Sourced by the analysis scripts: from the repo root, builds the release `propsonar` into $BIN and
# makes a scratch directory $WORK that is removed on exit.
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
cargo build --release --quiet -p propsonar
BIN="${CARGO_TARGET_DIR:-target}/release/propsonar"
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
