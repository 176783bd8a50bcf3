#!/usr/bin/env bash
# Installs the independent clients the tests run against the stack's outside interfaces
# (requirements.txt) into the `python3` the tests call. Idempotent: nothing is installed when the
# modules import already.
set -euo pipefail
cd "$(dirname "$0")"

if python3 -c "import websockets, google.protobuf, zenoh" 2>/dev/null; then
    exit 0
fi
echo "peers setup: installing $(grep -v '^#' requirements.txt | xargs) into $(command -v python3)"
# A Debian system interpreter refuses pip without the flag (PEP 668); a pyenv or venv one takes it.
python3 -m pip install -q -r requirements.txt 2>/dev/null \
    || python3 -m pip install -q --break-system-packages -r requirements.txt
python3 -c "import websockets, google.protobuf, zenoh"
