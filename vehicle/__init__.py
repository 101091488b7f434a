"""One simulated fixed-wing aircraft: a JSBSim FDM flown by our autopilot, served over MAVLink 2.

The vehicle knows nothing of swarms. Its core (`vehicle.aircraft`) is stepped on a clock
passed in; the MAVLink endpoint (`vehicle.mavlink`) turns bytes into commands and state
into telemetry; `python -m vehicle` runs both live on real sockets.
"""
