"""The swarm bus: signed, versioned frames, transports (UDP broadcast, Zenoh, in-memory) and faults.

Pieces, each one concern (pure unless noted):
- messages: typed dataclasses Beacon, Command, Plan, Ack, Progress.
- wire: the frame (version byte, header, msgpack body, HMAC-SHA256 tag); encode/decode.
- replay: per-sender boot epoch + counter window + time window (restart without lock-out).
- keys: resolve the swarm key (--key-file, SWARM_KEY, or --insecure demo key).
- node: BusNode.seal / BusNode.open, counting every rejection by reason.
- faults: FaultModel.decide -> drop or deliver at t (loss, loss by round, delay, jitter,
  partitions, range), seeded, shared by both transports.
- memory: in-memory medium for the lockstep runtime (simulated time, deliver_due(now_s)).
- receiver: the receiving end every live transport shares (own frames, fault injection, delays).
- udp: UDP broadcast transport for asyncio (I/O edge).
- zenoh_bus: Zenoh pub/sub transport for routed networks (I/O edge).
- bus_args: the `--bus udp|zenoh` and `--zenoh-*` flags, parsed into one BusConfig.
- bus: SwarmBus = BusNode + Transport: send(message, now_s), receive(now_s).
- stats: BusStats counters, report() -> {"sent", "delivered", "dropped", "rejected"}.
- __main__: `python -m companion.net listen | send`, a bus monitor and a one-message sender.

Import from the modules themselves: this package imports nothing, so a light user (the
container health check) does not pay for pydantic and the planner's models.

See docs/swarm-bus.md.
"""
