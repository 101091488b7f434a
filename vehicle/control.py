"""Who controls an aircraft: its companion (the swarm), a console, or its own failsafe.

The vehicle decides it and says it; the companion, the ground station and the map read it.
- `SWARM`: its own companion (same system id, component `COMPANION_COMPONENT`) commands it.
- `CONSOLE`: a mode change, mission upload or arm/disarm came from anyone else (a console, a
  ground station): the companion stops commanding it until it is released.
- `FAILSAFE`: the companion went silent past the vehicle's failsafe timeout; the vehicle flies
  its failsafe action on its own altitude layer until it is released.

On MAVLink the vehicle streams it as NAMED_VALUE_INT `CONTROL_VALUE_NAME` (the enum's value)
and announces every change in a STATUSTEXT. `RELEASE_COMMAND` (COMMAND_LONG, param1 = 1)
hands the aircraft back to the swarm; the ground station sends it for
`POST /api/aircraft/{id}/release`. `HOLD_ON_LAYER_COMMAND` flies RTL or LOITER on the
aircraft's own layer (a mode change like any other: from a console, a takeover).
"""

from __future__ import annotations

from enum import IntEnum

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

COMPANION_COMPONENT = mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER  # 191
CONTROL_VALUE_NAME = "SW_CTRL"  # NAMED_VALUE_INT names are at most 10 characters
RELEASE_COMMAND = mavlink2.MAV_CMD_USER_1  # param1 = 1: hand control back to the swarm
# param1 = 11 (RTL: circle home) or 12 (LOITER: circle here): fly it on this aircraft's own
# altitude layer and circle (the failsafe's rule), as the swarm's `rtl` and `hold` commands do
HOLD_ON_LAYER_COMMAND = mavlink2.MAV_CMD_USER_2


class Control(IntEnum):
    SWARM = 0
    CONSOLE = 1
    FAILSAFE = 2

    @property
    def label(self) -> str:
        """The name REST and the map show: swarm, console or failsafe."""
        return self.name.lower()
