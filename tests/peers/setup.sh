#!/usr/bin/env bash
# Installs the independent clients the tests run against the stack's outside interfaces
# (requirements.txt) into the `python3` the tests call. Idempotent: nothing is installed when the
# modules import already.
set -euo pipefail
cd "$(dirname "$0")"

# Cyclone DDS's ddsperf, the peer `stairctl bench chain` measures the hot chain's hops against
# (no test needs it; the bench says so where it is absent). Best effort: Debian's package, as root.
if ! command -v ddsperf >/dev/null && command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
    echo "peers setup: installing cyclonedds-tools (ddsperf) for stairctl bench chain"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q cyclonedds-tools >/dev/null 2>&1 \
        || echo "peers setup: cyclonedds-tools not installed; bench chain will report DDS absent"
fi

if python3 -c "import websockets, google.protobuf, zenoh" 2>/dev/null; then
    exit 0
fi
echo "peers setup: installing $(grep -v '^#' requirements.txt | xargs) into $(command -v python3)"
# A Debian system interpreter refuses pip without the flag (PEP 668); a pyenv or venv one takes it.
python3 -m pip install -q -r requirements.txt 2>/dev/null \
    || python3 -m pip install -q --break-system-packages -r requirements.txt
python3 -c "import websockets, google.protobuf, zenoh"
