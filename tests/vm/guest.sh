#!/usr/bin/env bash
# Runs inside the guest (tests/vm/run.sh boots it): brings up vcan0, vivid and a v4l2loopback node,
# runs the kernel-interface test binaries against them, then a whole climb over vcan0 with the
# camera through the loopback node. Writes every result into OUT (shared with the host).
#   guest.sh OUT REAL_TIME_FACTOR CLIMB(0|1) TEST_EXECUTABLE...
set -uo pipefail
out="$1"; rtf="$2"; climb="$3"; shift 3
root="$(cd "$(dirname "$0")/../.." && pwd)"
cd "$root"
status=0
echo 1 > "$out/guest_status"

modprobe vcan && ip link add dev vcan0 type vcan && ip link set vcan0 up || status=1
# vivid first: its capture node is /dev/video0 (GREY and YUYV at 640x480), its output /dev/video1.
modprobe vivid n_devs=1 node_types=0x101 || status=1
modprobe v4l2loopback devices=1 video_nr=10 exclusive_caps=0 card_label=stairsim || status=1
v4l2-ctl --list-devices || true
ip -d link show vcan0 || true
((status == 0)) || { echo "guest: device set-up failed"; exit 1; }

export STAIR_TEST_CAN_IF=vcan0 STAIR_TEST_V4L2_CAPTURE=/dev/video0 STAIR_TEST_V4L2_LOOP=/dev/video10
export STAIR_IPC_PREFIX="vm$$_"
export STAIR_TEST_SLOWDOWN=16

/usr/bin/time -f "%e" -o "$out/guest_eval_s" target/release/stairctl eval --runs 1 --json > /dev/null || status=1

for exe in "$@"; do
    name="$(basename "$exe" | sed 's/-[0-9a-f]*$//')"
    echo "guest: $name"
    if ! "$exe" --test-threads 1 --nocapture > "$out/$name.test.log" 2>&1; then
        echo "guest: $name FAILED"; tail -n 30 "$out/$name.test.log"; status=1
    fi
    grep -E "test result" "$out/$name.test.log" || true
done

if ((climb)); then
    # The bus of the whole climb recorded by can-utils, and bad frames injected into it during the
    # climb: a gyro frame of the wrong length, an error frame, a foreign id, every 10 s. The flight is
    # the paper's staircase cut to four risers: every phase of a climb, in the time the emulated
    # guest can spare in CI.
    candump -L "vcan0,0:0,#FFFFFFFF" > "$out/climb.candump" &
    candump_pid=$!
    rounds=4
    (
        sleep 20
        for _ in $(seq "$rounds"); do
            cansend vcan0 190#0102
            cansend vcan0 20000080#0000000000000000
            cansend vcan0 7F0#DEADBEEF
            sleep 10
        done
    ) &
    inject_pid=$!
    echo "guest: climb over vcan0 and /dev/video10 at real-time factor $rtf, $rounds rounds of bad frames injected"
    if ! target/release/stairctl climb --sim --seed 1 --can vcan0 --camera /dev/video10 \
        --scenario config/scenarios/short_flight.toml \
        --real-time-factor "$rtf" --out "$out/climb" --no-record --json > "$out/climb.json" 2> "$out/climb.err"; then
        echo "guest: climb FAILED"; tail -n 20 "$out/climb.err"; status=1
    fi
    wait "$inject_pid" 2>/dev/null
    kill "$candump_pid" 2>/dev/null; wait "$candump_pid" 2>/dev/null
    python3 - "$out/climb.json" <<'PY' || status=1
import json, sys
d = json.load(open(sys.argv[1]))
keys = ["outcome", "v_eff_cm_s", "theta_rms_deg", "ln_dl_dr_rms", "ascent_time_s", "wall_time_s", "real_time_factor"]
print("guest climb:", {k: d.get(k) for k in keys})
print("guest climb loop latency:", d.get("latency", {}).get("loop"))
print("guest climb restarts:", d.get("restarts"))
sys.exit(0 if d.get("outcome") == "completed" else 1)
PY
    # The recorded bus against the drive profile and the gyro board's frame: the injected
    # wrong-length gyro frames, and nothing else, are the violations.
    target/release/stairctl replay can --candump "$out/climb.candump" --json > "$out/climb.audit.json" 2> "$out/climb.audit.err"
    python3 - "$out/climb.audit.json" "$out/climb.candump" "$rounds" <<'PY' || { echo "guest: the climb's bus audit FAILED"; status=1; }
import json, sys
audit = json.load(open(sys.argv[1]))
lines = open(sys.argv[2]).read().splitlines()
rounds = int(sys.argv[3])
injected = {i + 1 for i, l in enumerate(lines) if l.endswith(" 190#0102")}
found = {v["line"] for v in audit["violations"]}
print("guest climb bus:", {k: audit[k] for k in ["lines", "frames", "malformed_lines", "error_frames", "violation_count", "duration_s"]},
      "gyro", audit["gyro"], "by kind", audit["by_kind"])
print("guest climb bus: drive transitions", [[t["to"] for t in d["transitions"]] for d in audit["drives"]])
assert len(injected) == rounds, f"{len(injected)} injected gyro frames recorded, not {rounds}"
assert audit["violation_count"] == rounds and found == injected, f"violations {audit['violations']} against the injected lines {sorted(injected)}"
assert sum(audit["error_frames"].values()) >= rounds, audit["error_frames"]
assert not any(audit["malformed_lines"].values()), audit["malformed_lines"]
PY
    if [[ "${STAIR_VM_COMPARE:-0}" == 1 ]]; then
        echo "guest: the same climb over the shared-memory bus and topic camera"
        target/release/stairctl climb --sim --seed 1 --real-time-factor "$rtf" --out "$out/climb-shm" \
            --scenario config/scenarios/short_flight.toml \
            --no-record --json > "$out/climb-shm.json" 2> "$out/climb-shm.err" || true
        python3 -c "import json; d = json.load(open('$out/climb-shm.json')); print('guest shm climb:', {k: d.get(k) for k in ['outcome', 'v_eff_cm_s', 'theta_rms_deg', 'ln_dl_dr_rms', 'ascent_time_s', 'wall_time_s']})" || true
    fi
fi
rm -f /dev/shm/"${STAIR_IPC_PREFIX}"* 2>/dev/null || true
echo "$status" > "$out/guest_status"
exit "$status"
