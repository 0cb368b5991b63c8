#!/usr/bin/env bash
# Mutation testing of the core crate with cargo-mutants (docs/testing.md).
#
#   bash scripts/mutants.sh --install          install cargo-mutants (pinned) into .tools/ only
#   bash scripts/mutants.sh                    the full run over crates/softex (hours on 2 cores)
#   bash scripts/mutants.sh --file crates/softex/src/model/key.rs [--re 'world_from_texture']
#                                              a bounded run on what a change touches
#   bash scripts/mutants.sh --in-diff <(git diff main)   only the mutants on changed lines
#
# Everything after the script's name goes to `cargo mutants`. The configuration (the test
# command, the timeout, the exclusions and why) is .cargo/mutants.toml; equivalent mutants, each
# with its reason, are .cargo/mutants-equivalent.txt. Output: target/mutants/mutants.out/
# (outcomes.json, caught.txt, missed.txt, timeout.txt, unviable.txt).
set -euo pipefail
cd "$(dirname "$0")/.."

CARGO_MUTANTS_VERSION=27.1.0
TOOLS=.tools/cargo-mutants
BIN="$TOOLS/bin/cargo-mutants"

if ! "$BIN" mutants --version 2>/dev/null | grep -qF "$CARGO_MUTANTS_VERSION"; then
    cargo install --locked --quiet --root "$TOOLS" --version "$CARGO_MUTANTS_VERSION" cargo-mutants
fi
if [ "${1:-}" = "--install" ]; then
    "$BIN" mutants --version
    exit 0
fi
export CARGO_INCREMENTAL=0
# `cargo-mutants mutants ...`: the binary run as the cargo subcommand it is.
exec "$BIN" mutants --package softex --output target/mutants "$@"
