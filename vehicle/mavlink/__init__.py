"""MAVLink 2 endpoint of one aircraft: protocol state machines over byte links, no sockets inside."""
