"""The swarm bus: signed, versioned wire format, transports (UDP broadcast, in-memory) and fault injection."""
