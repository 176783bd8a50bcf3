#!/usr/bin/env bash
# The virtual-machine harness: runs, inside a stock Debian kernel booted with virtme-ng, the tests
# that need kernel interfaces this machine's kernel lacks (socketcan on vcan0; V4L2 on vivid and on
# a v4l2loopback node) and a whole climb over vcan0 and the loopback camera at a real-time factor
# the emulated guest sustains. KVM guests hang on this machine, so the guest is emulated (TCG).
#
#   tests/vm/run.sh [--out DIR] [--real-time-factor F] [--no-climb] [--compare]
#
# --compare also climbs the same seed over the shared-memory bus and topic camera in the guest;
# --no-tests runs only the climb.
#
# Builds on the host first (the guest sees this filesystem and runs the host's binaries unchanged),
# installs what it needs (tests/vm/setup.sh), and exits non-zero if any test or the climb failed.
# Results: DIR (default target/vm) holds each test binary's log, climb.json and guest.log.
set -euo pipefail
cd "$(dirname "$0")/../.."
root="$(pwd)"

out="$root/target/vm"
rtf="0.1"
climb=1
compare=0
no_tests=0
while (($#)); do
    case "$1" in
        --out) out="$(realpath -m "$2")"; shift 2 ;;
        --real-time-factor) rtf="$2"; shift 2 ;;
        --no-climb) climb=0; shift ;;
        --compare) compare=1; shift ;;
        --no-tests) no_tests=1; shift ;;
        *) echo "usage: $0 [--out DIR] [--real-time-factor F] [--no-climb] [--compare] [--no-tests]" >&2; exit 2 ;;
    esac
done

bash tests/vm/setup.sh
export PATH="${STAIR_VNG_VENV:-/opt/vng}/bin:$PATH"
kernel="$(ls /boot/vmlinuz-*-amd64 | sort -V | tail -n1)"

echo "== vm: build on the host"
cargo build --release --workspace
mapfile -t tests < <(cargo test --release -p system_tests --test kernel_can --test kernel_v4l2 \
    --no-run --message-format=json 2>/dev/null |
    python3 -c 'import json, sys
for line in sys.stdin:
    m = json.loads(line)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["kind"] == ["test"]:
        print(m["executable"])')
((no_tests)) && tests=()
((no_tests || ${#tests[@]} == 2)) || { echo "vm: expected the kernel_can and kernel_v4l2 test binaries, got: ${tests[*]}" >&2; exit 1; }

rm -rf "$out"
mkdir -p "$out"
echo "== vm: the guest's speed against the host's (one fast-mode climb)"
/usr/bin/time -f "%e" -o "$out/host_eval_s" target/release/stairctl eval --runs 1 --json > /dev/null

echo "== vm: boot $kernel (TCG) and run the kernel-interface tests$( ((climb)) && echo " and a climb at real-time factor $rtf")"
start=$(date +%s)
status=0
timeout --kill-after=30 2400 vng --disable-kvm --cpus 2 -m 4G -r "$kernel" --rwdir "$out" \
    --exec "STAIR_VM_COMPARE=$compare bash $root/tests/vm/guest.sh $out $rtf $climb ${tests[*]}" < /dev/null > "$out/guest.log" 2>&1 || status=$?
echo "vm: guest ran $(( $(date +%s) - start )) s, status $status"
tail -n 40 "$out/guest.log"
for f in "$out"/*.test.log; do
    [[ -f "$f" ]] && { echo "--- $(basename "$f")"; grep -E "^test |test result|skipped|figure" "$f" || true; }
done
if [[ -f "$out/guest_eval_s" ]]; then
    python3 -c "h=float(open('$out/host_eval_s').read()); g=float(open('$out/guest_eval_s').read()); print(f'vm: one fast-mode climb: host {h:.2f} s, guest {g:.2f} s, slowdown {g/h:.1f}x')"
fi
[[ -f "$out/guest_status" ]] || { echo "vm: the guest wrote no status (it did not finish)" >&2; exit 1; }
guest_status="$(cat "$out/guest_status")"
((status == 0 && guest_status == 0)) || { echo "vm: FAILED (vng $status, guest $guest_status)" >&2; exit 1; }
echo "== vm passed"
