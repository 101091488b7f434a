"""Prometheus text exposition (format 0.0.4) of the ground station's counters and gauges."""

from __future__ import annotations

import time

from gcs.state import GcsState


def _line(name: str, value: float, labels: dict[str, str] | None = None) -> str:
    if not labels:
        return f"{name} {value}"
    body = ",".join(f'{k}="{_escape(v)}"' for k, v in sorted(labels.items()))
    return f"{name}{{{body}}} {value}"


def _escape(value: str) -> str:
    return value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")


def render(state: GcsState) -> str:
    """All metrics as one text page; gauges read the live state at call time."""
    out: list[str] = []

    def family(name: str, kind: str, doc: str, samples: list[tuple[float, dict[str, str] | None]]) -> None:
        out.append(f"# HELP {name} {doc}")
        out.append(f"# TYPE {name} {kind}")
        out.extend(_line(name, value, labels) for value, labels in samples)

    family(
        "gcs_uptime_seconds",
        "gauge",
        "Seconds since the app started.",
        [(round(time.monotonic() - state.started_monotonic_s, 3), None)],
    )
    family(
        "gcs_http_requests_total",
        "counter",
        "HTTP requests by method and status.",
        [(n, {"method": m, "status": str(s)}) for (m, s), n in sorted(state.http_requests.items())],
    )
    family(
        "gcs_commands_accepted_total",
        "counter",
        "Commands accepted by kind.",
        [(n, {"kind": k}) for k, n in sorted(state.commands_accepted.items())],
    )
    fan = state.fanout
    family(
        "gcs_ws_clients", "gauge", "Connected telemetry WebSocket clients.", [(len(fan.subscribers), None)]
    )
    family(
        "gcs_ws_frames_published_total", "counter", "Telemetry frames built.", [(fan.frames_published, None)]
    )
    family("gcs_ws_frames_queued_total", "counter", "Frames queued to clients.", [(fan.frames_queued, None)])
    family(
        "gcs_ws_clients_dropped_total",
        "counter",
        "Clients dropped for falling behind.",
        [(fan.clients_dropped, None)],
    )
    links = state.fleet.aircraft.values()
    family(
        "gcs_mavlink_messages_total",
        "counter",
        "MAVLink messages received per aircraft.",
        [(t.link.messages, {"aircraft": str(t.aircraft_id)}) for t in links],
    )
    family(
        "gcs_mavlink_link_up",
        "gauge",
        "1 when the TCP link to the aircraft is connected.",
        [(int(t.link.connected), {"aircraft": str(t.aircraft_id)}) for t in links],
    )
    family(
        "gcs_mavlink_reconnects_total",
        "counter",
        "TCP connects after the first, per aircraft.",
        [(max(0, t.link.connects - 1), {"aircraft": str(t.aircraft_id)}) for t in links],
    )
    family(
        "gcs_companion_errors",
        "gauge",
        "Cases a companion could not handle, by reason (its latest report).",
        [(n, {"aircraft": str(a), "reason": r}) for (a, r), n in sorted(state.companion_errors.items())],
    )
    return "\n".join(out) + "\n"
