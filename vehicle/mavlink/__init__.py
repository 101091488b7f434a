"""MAVLink 2 endpoint of one aircraft: protocol state machines over byte links, no sockets inside.

`MavlinkEndpoint` is the whole protocol side of a vehicle: feed it bytes per link with
`receive(link_id, data, now_s)`, collect what to send with `poll(now_s)`. Its concerns live in
separate modules: `framing` (bytes to messages, resynchronising on garbage), `codec` (encoding),
`identity` (HEARTBEAT, AUTOPILOT_VERSION, TIMESYNC, SYSTEM_TIME), `telemetry` (state to
messages), `streams` (rates per link), `mission` (mission microservice), `params` (parameter
microservice), `ftp` (read-only FTP of the packed parameter file, `param_pack`), `commands`
(COMMAND_LONG/INT, SET_MODE). The live runtime (`vehicle.live`) and the
lockstep runtime drive the same endpoint.
"""

from __future__ import annotations

from vehicle.mavlink.endpoint import EndpointStats, MavlinkEndpoint

__all__ = ["EndpointStats", "MavlinkEndpoint"]
