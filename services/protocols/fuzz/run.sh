#!/usr/bin/env bash
# Runs every fuzz target of stair_protocols for a bounded time, for CI and by hand:
#   services/protocols/fuzz/run.sh            # 20 s per target
#   FUZZ_SECONDS=300 services/protocols/fuzz/run.sh
# Needs cargo-fuzz (`cargo install cargo-fuzz --locked`). The machine has a stable toolchain only;
# cargo fuzz passes nightly -Z flags (sanitizer), which RUSTC_BOOTSTRAP=1 lets stable rustc accept.
# Seeds: the real byte vectors in shared/data (read in place, never copied into the repository).
# Exits non-zero on the first crash; the reproducer lands in fuzz/artifacts/<target>/.
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
seconds="${FUZZ_SECONDS:-20}"
data="$here/../../../../shared/data"

if ! command -v cargo-fuzz >/dev/null 2>&1; then
    echo "run.sh: cargo-fuzz not found; install it with: cargo install cargo-fuzz --locked" >&2
    exit 2
fi
export RUSTC_BOOTSTRAP=1

cd "$here/.."
for target in lms200_stream tcm2_stream canopen_decode; do
    corpus="$here/corpus/$target"
    mkdir -p "$corpus"
    seeds=()
    case "$target" in
        lms200_stream) [[ -d "$data/sick" ]] && seeds+=("$data/sick") ;;
        tcm2_stream) [[ -d "$data/tcm2" ]] && seeds+=("$data/tcm2") ;;
    esac
    echo "== fuzz $target for ${seconds}s"
    cargo fuzz run --fuzz-dir "$here" "$target" "$corpus" "${seeds[@]}" -- \
        -max_total_time="$seconds" -print_final_stats=1
done
echo "== fuzz: all targets ran ${seconds}s without a crash"
