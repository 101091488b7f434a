"""One router per resource: scenarios, aircraft, commands, telemetry, health (plus the page)."""
