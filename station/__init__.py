"""The ground station's core, without I/O: what the ground station and both runtimes share.

- `scenario`: the scenario file's schema (one pydantic model), loading and its errors.
- `progress`: folding each member's Progress into one command status.
- `director`: the command queue and lifecycle as a pure state machine.
- `ground`: `GroundStation`, the one ground-station object both shells drive: envelope
  dispatch, timeline expansion, scenario starts, faults as a command, the store's change records.

It imports `companion` (the bus's typed commands and messages) and `vehicle`, never `gcs` or
`swarm`: `gcs/` (asyncio, SQLite, the bus socket) and `swarm/` (the lockstep runtime, the CLI)
are the shells that feed it messages and `now_s`.
"""
