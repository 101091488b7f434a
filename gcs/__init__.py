"""The ground station: FastAPI app, scenario store, telemetry, live map. It never plans for the swarm.

It collects MAVLink telemetry from every vehicle (`gcs.mavlink_client`, `gcs.telemetry`),
stores scenarios and command history in SQLite (`gcs.store`), hands commands to a
`gcs.sink.CommandSink` (the swarm bus), and serves the REST/WebSocket API and the live map
(`gcs.app.create_app`). Run it with `python -m gcs`.
"""
