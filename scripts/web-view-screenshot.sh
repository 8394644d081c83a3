#!/usr/bin/env bash
# Writes docs/web-view.png: the live web view of `propsonar listen --web` on a simulated wall
# moving from 0.3 to 0.8 m over 30 s (raw PCM piped in), loaded in headless Chromium once every
# estimate is out. Uses the helpers of the web view's test (tests/peers/webview.py).
# Usage: scripts/web-view-screenshot.sh [PROPSONAR_BIN]   (default target/debug/propsonar)
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${1:-target/debug/propsonar}"
work=target/web-view
mkdir -p "$work"
"$bin" simulate --distance 0.3 --to 0.8 --motion ramp --duration 30 --out "$work/ramp.wav" 2>/dev/null
python3 - "$bin" "$work/ramp.wav" "$PWD/docs/web-view.png" <<'PY'
import sys
from pathlib import Path

sys.path.insert(0, "tests/peers")
from webview import ListeningSensor, chromium, free_tcp_port

binary, wav, png = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
port = free_tcp_port()
sensor = ListeningSensor(binary, wav, port)
try:
    sensor.wait_for_time(29.9)
    chromium(f"http://127.0.0.1:{port}/", f"--screenshot={png}", "--window-size=1100,640",
             "--hide-scrollbars")
finally:
    sensor.close()
print(png)
PY
