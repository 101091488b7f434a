"""The live map under load: N aircraft of telemetry drawn in real headless Chromium.

Runs `python -m gcs` as a subprocess fed by N pymavlink peers (benchmarks/gcs_load.py's, at
--rate-hz each, in a thread of this process), opens the map in Debian's chromium through
playwright for --seconds, and measures in the page: the time `render(frame)` takes per
telemetry frame (map, table, commands panel, plots if present) and the interval between
animation frames (what the user sees: 16.7 ms at 60 Hz; long gaps are jank). Also the ground
station's CPU. Prints one JSON line.

    .venv/bin/python benchmarks/map_frames.py --aircraft 50 --rate-hz 10 --seconds 20
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
from playwright.sync_api import sync_playwright

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gcs_load import cpu_seconds, free_port, percentile, serve_peer

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
TOKEN = "bench"
# Wraps the page's render(frame) to time it, and counts animation-frame intervals.
INSTRUMENT = """() => {
  window.bench = { render: [], raf: [] };
  const original = render;
  render = (frame) => {
    const t = performance.now();
    original(frame);
    window.bench.render.push(performance.now() - t);
  };
  let last = performance.now();
  const tick = (now) => { window.bench.raf.push(now - last); last = now; requestAnimationFrame(tick); };
  requestAnimationFrame(tick);
}"""


def start_peers(
    count: int, rate_hz: float
) -> tuple[list[int], asyncio.AbstractEventLoop, asyncio.Event, threading.Thread]:
    """N peers serving in a background event loop: their ports, the loop, its stop event and thread."""
    loop = asyncio.new_event_loop()
    stop = asyncio.Event()
    ports: list[int] = []
    ready = threading.Event()

    async def serve() -> None:
        streams: list[asyncio.Task[None]] = []
        servers = []
        for i in range(1, count + 1):
            server, port = await serve_peer(i, rate_hz, stop, streams)
            servers.append(server)
            ports.append(port)
        ready.set()
        await stop.wait()
        for server in servers:
            server.close()
        await asyncio.gather(*streams, return_exceptions=True)  # each ends on the stop event

    thread = threading.Thread(target=loop.run_until_complete, args=(serve(),), daemon=True)
    thread.start()
    ready.wait(30)
    return ports, loop, stop, thread


def summary(values: list[float]) -> dict[str, float]:
    return {
        "p50": round(statistics.median(values), 2),
        "p95": round(percentile(values, 0.95), 2),
        "p99": round(percentile(values, 0.99), 2),
        "max": round(max(values), 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--aircraft", type=int, default=50)
    parser.add_argument("--rate-hz", type=float, default=10.0)
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    ports, loop, stop, peers = start_peers(args.aircraft, args.rate_hz)
    aircraft = ",".join(f"{i}:127.0.0.1:{port}" for i, port in enumerate(ports, start=1))
    http_port = free_port()
    url = f"http://127.0.0.1:{http_port}"
    with tempfile.TemporaryDirectory() as data_dir:
        command = [sys.executable, "-m", "gcs", "--port", str(http_port), "--data-dir", data_dir]
        command += ["--aircraft", aircraft, "--origin", "47,8"]
        env = {**os.environ, "SWARM_GCS_TOKEN": TOKEN}
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        gcs = subprocess.Popen(command, cwd=ROOT, env=env, **quiet)
        try:
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:
                try:
                    if httpx.get(f"{url}/healthz").json()["links_up"] == args.aircraft:
                        break
                except httpx.TransportError:
                    pass
                time.sleep(0.2)
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--disable-gpu"])
                page = browser.new_page(viewport={"width": 1400, "height": 900})
                errors: list[str] = []
                page.on("pageerror", lambda exc: errors.append(str(exc)))
                page.goto(f"{url}/#token={TOKEN}")
                page.wait_for_function(f"() => gcsMap.layers.aircraft.getLayers().length === {args.aircraft}")
                page.evaluate(INSTRUMENT)
                cpu0, wall0 = cpu_seconds(gcs.pid), time.monotonic()
                page.wait_for_timeout(args.seconds * 1000)
                cpu = (cpu_seconds(gcs.pid) - cpu0) / (time.monotonic() - wall0)
                bench = page.evaluate("() => window.bench")
                browser.close()
        finally:
            gcs.terminate()
            gcs.wait(10)
            loop.call_soon_threadsafe(stop.set)
            peers.join(10)
    raf = bench["raf"][1:]
    print(
        json.dumps(
            {
                "aircraft": args.aircraft,
                "rate_hz": args.rate_hz,
                "seconds": args.seconds,
                "frames_rendered": len(bench["render"]),
                "render_ms": summary(bench["render"]),
                "animation_frame_interval_ms": summary(raf),
                "animation_frames_over_50ms": sum(1 for v in raf if v > 50.0),
                "gcs_cpu_pct": round(100 * cpu, 1),
                "page_errors": errors,
            }
        )
    )


if __name__ == "__main__":
    main()
