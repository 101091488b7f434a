"""The swarm bus: signed, versioned wire format, transports (UDP broadcast, in-memory) and fault injection.

Pieces, each one concern (pure unless noted):
- messages: typed dataclasses Beacon, Command, Plan, Ack, Progress.
- wire: the frame (version byte, header, msgpack body, HMAC-SHA256 tag); encode/decode.
- replay: per-sender boot epoch + counter window + time window (restart without lock-out).
- keys: resolve the swarm key (--key-file, SWARM_KEY, or --insecure demo key).
- node: BusNode.seal / BusNode.open, counting every rejection by reason.
- faults: FaultModel.decide -> drop or deliver at t (loss, loss by round, delay, jitter,
  partitions, range), seeded, shared by both transports.
- memory: in-memory medium for the lockstep runtime (simulated time, deliver_due(now_s)).
- udp: UDP broadcast transport for asyncio (I/O edge).
- bus: SwarmBus = BusNode + Transport: send(message, now_s), receive(now_s).
- stats: BusStats counters, report() -> {"sent", "delivered", "dropped", "rejected"}.
- __main__: `python -m companion.net listen | send`, a bus monitor and a one-message sender.

Import from the modules themselves: this package imports nothing, so a light user (the
container health check) does not pay for pydantic and the planner's models.

See docs/swarm-bus.md.
"""
