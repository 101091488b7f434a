"""Who controls the aircraft (`vehicle.control.Control`): takeovers, release, companion-loss failsafe.

A pure state machine beside the endpoint: it is told who sent what and when (a sender is a
MAVLink (system, component) pair) and answers whether a command may run, what control became,
and what the failsafe must fly. The endpoint executes and announces; nothing here touches the
aircraft. The rules (docs/autopilot.md, Control of the aircraft):

- A steering change (mode, mission, arm/disarm) accepted from anyone but the aircraft's own
  companion (our system id, component `COMPANION_COMPONENT`) is a takeover: control becomes
  CONSOLE. A refused one changes nothing.
- While CONSOLE or FAILSAFE every steering command of the companion is refused, so a companion
  bug cannot take the aircraft back; consoles keep full control.
- `RELEASE_COMMAND` (param1 = 1) from anyone but the companion hands control back to SWARM.
- Companion loss: armed, in the air, control SWARM, and no frame from the companion for
  FS_COMP_TIMEOUT seconds (of the endpoint's clock) since the first one ever heard: control
  becomes FAILSAFE and the aircraft flies FS_COMP_ACTION on its own altitude layer until released.
- Battery low / critical (`vehicle.battery`, judged by the endpoint): in any control state, an
  action BATT_FS_LOW_ACT / BATT_FS_CRT_ACT other than 0 makes control FAILSAFE and the aircraft
  flies RTL on its own layer, as the companion-loss failsafe does.
- Fence breach (`vehicle.fence`, judged by the endpoint): in any control state, FENCE_ACTION 1
  makes control FAILSAFE and the aircraft flies RTL on its own layer; 0 only reports it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.battery import BatteryLevel, BatteryThresholds
from vehicle.control import COMPANION_COMPONENT, Control
from vehicle.model import Mode, ParamStore, VehicleState
from vehicle.params import PARAM_SPECS

M = mavlink2
Sender = tuple[int, int]  # (system id, component id) of a frame
MIN_SILENCE_S = 5.0  # runtime seconds (wall, live) a companion must be silent to be lost
FS_ACTIONS = {1: Mode.RTL, 2: Mode.LOITER}  # FS_COMP_ACTION -> mode; 0: no failsafe
# BATT_FS_LOW_ACT / BATT_FS_CRT_ACT -> mode: 1 RTL; 2 land, which ArduPlane flies as RTL when the
# mission has no landing sequence (ours never has: no landing); 0: no action
BATTERY_ACTIONS = {1: Mode.RTL, 2: Mode.RTL}
_BATTERY_ACTION_PARAM = {BatteryLevel.LOW: "BATT_FS_LOW_ACT", BatteryLevel.CRITICAL: "BATT_FS_CRT_ACT"}
FENCE_ACTIONS = {1: Mode.RTL}  # FENCE_ACTION -> mode; 0: report only
_DEFAULTS = {spec.name: spec.default for spec in PARAM_SPECS}
# what the failsafe reads; a store that lacks one (a test stand-in) gets the default
_PARAMS = (
    "FS_COMP_TIMEOUT",
    "FS_COMP_ACTION",
    "FS_LAYER_M",
    "FS_LAYERS",
    "FS_RING_M",
    "RTL_ALTITUDE",
    "LOITER_RADIUS",
    "BATT_CAPACITY",
    "BATT_LOW_MAH",
    "BATT_CRT_MAH",
    "BATT_LOW_VOLT",
    "BATT_CRT_VOLT",
    "BATT_FS_LOW_ACT",
    "BATT_FS_CRT_ACT",
    "FENCE_ENABLE",
    "FENCE_ACTION",
    "FENCE_ALT_MIN",
    "FENCE_ALT_MAX",
)


@dataclass(frozen=True, slots=True)
class LayerHold:
    """What the failsafe flies: RTL or LOITER at `alt_rel_m` above home on a `radius_m` circle."""

    mode: Mode
    alt_rel_m: float
    radius_m: float


def layer_hold(aircraft_id: int, mode: Mode, param: Callable[[str], float]) -> LayerHold:
    """The aircraft's own failsafe layer: id-1 counts layers FS_LAYER_M apart above RTL_ALTITUDE,
    and every FS_LAYERS ids the circle grows by FS_RING_M, so two aircraft that share a layer
    (ids FS_LAYERS apart) circle on radii at least FS_RING_M apart."""
    layers = max(int(param("FS_LAYERS")), 1)
    layer, ring = (aircraft_id - 1) % layers, (aircraft_id - 1) // layers
    return LayerHold(
        mode,
        param("RTL_ALTITUDE") + param("FS_LAYER_M") * layer,
        param("LOITER_RADIUS") + param("FS_RING_M") * ring,
    )


class ControlAuthority:
    """Control of one aircraft (system `system_id`); see the module docstring for the rules."""

    def __init__(self, system_id: int, params: ParamStore) -> None:
        self.system_id = system_id
        self.companion: Sender = (system_id, COMPANION_COMPONENT)
        self.control = Control.SWARM
        self.companion_heard_s: float | None = None  # newest frame of the companion (None: never)
        self.companion_heard_runtime_s = -math.inf  # the same, on the runtime's clock
        self._params = params
        declared = {spec.name for spec in params.specs()}
        self._own = {name for name in _PARAMS if name in declared}
        self._refusal_said = False  # the companion was told once since the last change

    def param(self, name: str) -> float:
        """A failsafe parameter from the store, or its default where the store has none (stand-ins)."""
        return self._params.get(name) if name in self._own else _DEFAULTS[name]

    def is_companion(self, sender: Sender) -> bool:
        return sender == self.companion

    def heard(self, sender: Sender, now_s: float, runtime_s: float) -> None:
        """Any frame received (after signing checks) at simulated `now_s` and the runtime's own
        clock `runtime_s` (wall seconds live); only the companion's count."""
        if sender == self.companion:
            self.companion_heard_s = now_s
            self.companion_heard_runtime_s = runtime_s

    # commands ---------------------------------------------------------------------------------
    def refusal(self, sender: Sender) -> tuple[bool, str]:
        """(refused, reason) for a steering command: refused when the companion sends it while
        control is not SWARM; the reason is given once per control change ('' after that)."""
        if sender != self.companion or self.control == Control.SWARM:
            return False, ""
        if self._refusal_said:
            return True, ""
        self._refusal_said = True
        return True, f"companion refused: control is {self.control.label}"

    def steered(self, sender: Sender, what: str) -> str:
        """An accepted steering change (`what`: a mode name, arm, disarm, mission) by `sender`:
        from anyone but the companion it is a takeover. The announcement, or '' for no change."""
        if sender == self.companion or self.control == Control.CONSOLE:
            return ""
        self._set(Control.CONSOLE)
        return f"takeover: {what} by {sender[0]}/{sender[1]}"

    def release(self, sender: Sender, param1: float) -> tuple[int, str]:
        """RELEASE_COMMAND: (MAV_RESULT, announcement or refusal reason)."""
        if sender == self.companion:
            return M.MAV_RESULT_DENIED, "release: only a console may release control"
        if param1 != 1.0:
            return M.MAV_RESULT_DENIED, "release: param1 must be 1"
        if self.control == Control.SWARM:
            return M.MAV_RESULT_ACCEPTED, ""
        self._set(Control.SWARM)
        return M.MAV_RESULT_ACCEPTED, f"control: swarm (released by {sender[0]}/{sender[1]})"

    # failsafe ---------------------------------------------------------------------------------
    def failsafe_due_s(self) -> float:
        """When the companion-loss failsafe falls due (inf: never heard, or not SWARM); a cheap
        check the endpoint makes on every poll before it reads the aircraft's state."""
        heard = self.companion_heard_s
        if heard is None or self.control != Control.SWARM:
            return math.inf
        return heard + self.param("FS_COMP_TIMEOUT")

    def failsafe(self, now_s: float, state: VehicleState, runtime_s: float) -> LayerHold | None:
        """Trip the companion-loss failsafe if it is due and the aircraft is armed in the air:
        control becomes FAILSAFE and the answer is what to fly (None: nothing to do). Due is
        FS_COMP_TIMEOUT simulated seconds, and at least `MIN_SILENCE_S` on the runtime's clock:
        a companion its host stalled for a moment at a high speedup is not lost."""
        if not (now_s >= self.failsafe_due_s() and state.armed and state.in_air):
            return None
        if runtime_s - self.companion_heard_runtime_s < MIN_SILENCE_S:
            return None
        mode = FS_ACTIONS.get(int(self.param("FS_COMP_ACTION")))
        if mode is None:
            return None
        self._set(Control.FAILSAFE)
        return self.layer(mode)

    def fence_failsafe(self) -> LayerHold | None:
        """A new fence breach (armed, in the air): FENCE_ACTION 1 makes control FAILSAFE (from
        any state) and the answer is RTL on this aircraft's layer; None for 0 (report only)."""
        mode = FENCE_ACTIONS.get(int(self.param("FENCE_ACTION")))
        if mode is None:
            return None
        self._set(Control.FAILSAFE)
        return self.layer(mode)

    def battery_thresholds(self) -> BatteryThresholds:
        """BATT_LOW_MAH, BATT_CRT_MAH, BATT_LOW_VOLT, BATT_CRT_VOLT as they are now."""
        p = self.param
        return BatteryThresholds(p("BATT_LOW_MAH"), p("BATT_CRT_MAH"), p("BATT_LOW_VOLT"), p("BATT_CRT_VOLT"))

    def battery_failsafe(self, level: BatteryLevel) -> LayerHold | None:
        """A battery failsafe level just reached (armed, in the air): with an action, control
        becomes FAILSAFE (from any state) and the answer is the layer to fly; None for action 0."""
        mode = BATTERY_ACTIONS.get(int(self.param(_BATTERY_ACTION_PARAM[level])))
        if mode is None:
            return None
        self._set(Control.FAILSAFE)
        return self.layer(mode)

    def layer(self, mode: Mode) -> LayerHold:
        """This aircraft's own layer and circle for `mode` (RTL or LOITER)."""
        return layer_hold(self.system_id, mode, self.param)

    def _set(self, control: Control) -> None:
        self.control = control
        self._refusal_said = False
