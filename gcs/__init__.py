"""The ground station: FastAPI app, scenario store, telemetry, live map. It never plans for the swarm."""
