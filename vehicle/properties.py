"""Typed catalog of the JSBSim properties the vehicle reads and writes.

Every property string lives here and nowhere else. `PropertyNodes` resolves each name once to
a JSBSim property node so the step loop calls `get_double_value`/`set_double_value` on cached
nodes (about 0.1 us each) instead of looking strings up.
"""

from __future__ import annotations

from enum import StrEnum
from typing import Any


class Prop(StrEnum):
    """JSBSim property names (JSBSim's own units: feet, knots, radians unless suffixed)."""

    # initial conditions
    IC_LAT_DEG = "ic/lat-geod-deg"
    IC_LON_DEG = "ic/long-gc-deg"
    IC_ALT_MSL_FT = "ic/h-sl-ft"
    IC_TERRAIN_FT = "ic/terrain-elevation-ft"
    IC_VT_KTS = "ic/vt-kts"
    IC_PSI_DEG = "ic/psi-true-deg"
    IC_THETA_DEG = "ic/theta-deg"
    IC_PHI_DEG = "ic/phi-deg"
    IC_GAMMA_DEG = "ic/gamma-deg"
    IC_P_RADPS = "ic/p-rad_sec"
    IC_Q_RADPS = "ic/q-rad_sec"
    IC_R_RADPS = "ic/r-rad_sec"
    # position and attitude
    LAT_DEG = "position/lat-geod-deg"
    LON_DEG = "position/long-gc-deg"
    ALT_MSL_FT = "position/h-sl-ft"
    PHI_RAD = "attitude/phi-rad"
    THETA_RAD = "attitude/theta-rad"
    PSI_RAD = "attitude/psi-rad"
    # velocities
    V_NORTH_FPS = "velocities/v-north-fps"
    V_EAST_FPS = "velocities/v-east-fps"
    V_DOWN_FPS = "velocities/v-down-fps"
    VT_FPS = "velocities/vt-fps"
    P_RADPS = "velocities/p-rad_sec"
    Q_RADPS = "velocities/q-rad_sec"
    R_RADPS = "velocities/r-rad_sec"
    ALPHA_DEG = "aero/alpha-deg"
    BETA_DEG = "aero/beta-deg"
    # controls
    THROTTLE_CMD = "fcs/throttle-cmd-norm"
    THROTTLE_POS = "fcs/throttle-pos-norm"
    AILERON_CMD = "fcs/aileron-cmd-norm"
    ELEVATOR_CMD = "fcs/elevator-cmd-norm"
    RUDDER_CMD = "fcs/rudder-cmd-norm"
    PITCH_TRIM_CMD = "fcs/pitch-trim-cmd-norm"
    ROLL_TRIM_CMD = "fcs/roll-trim-cmd-norm"
    YAW_TRIM_CMD = "fcs/yaw-trim-cmd-norm"
    ELEVATOR_POS_RAD = "fcs/elevator-pos-rad"
    AILERON_POS_RAD = "fcs/aileron-pos-rad"
    RUDDER_POS_RAD = "fcs/rudder-pos-rad"
    # inner loops (systems/uav25-inner-loops.xml)
    AP_ATTITUDE_HOLD = "ap/attitude-hold"
    AP_ROLL_CMD_RAD = "ap/roll-cmd-rad"
    AP_PITCH_CMD_RAD = "ap/pitch-cmd-rad"
    AP_INTEGRATOR_TRIGGER = "ap/integrator-trigger"
    # propulsion
    SET_RUNNING = "propulsion/set-running"
    PROP_RPM = "propulsion/engine/propeller-rpm"
    ENGINE_POWER_HP = "propulsion/engine/power-hp"
    THRUST_LBS = "propulsion/engine/thrust-lbs"
    # atmosphere: wind (NED, feet per second)
    WIND_NORTH_FPS = "atmosphere/wind-north-fps"
    WIND_EAST_FPS = "atmosphere/wind-east-fps"
    WIND_DOWN_FPS = "atmosphere/wind-down-fps"
    # atmosphere: turbulence (vehicle/air.py); the seed first, the model starts from it
    RANDOM_SEED = "atmosphere/randomseed"
    TURB_TYPE = "atmosphere/turb-type"
    TURB_WIND_20FT_FPS = "atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"
    TURB_SEVERITY = "atmosphere/turbulence/milspec/severity"
    TOTAL_WIND_NORTH_FPS = "atmosphere/total-wind-north-fps"
    TOTAL_WIND_EAST_FPS = "atmosphere/total-wind-east-fps"
    TOTAL_WIND_DOWN_FPS = "atmosphere/total-wind-down-fps"
    # simulation
    SIM_TIME_S = "simulation/sim-time-sec"
    DO_SIMPLE_TRIM = "simulation/do_simple_trim"


class PropertyNodes:
    """Cached JSBSim property nodes, one per `Prop`, resolved at construction."""

    __slots__ = ("_nodes",)

    def __init__(self, fdm: Any, props: tuple[Prop, ...] = tuple(Prop)) -> None:
        manager = fdm.get_property_manager()
        nodes: dict[Prop, Any] = {}
        for prop in props:
            node = manager.get_node(str(prop), False)
            if node is None:
                raise KeyError(f"JSBSim property {str(prop)!r} does not exist in the loaded model")
            nodes[prop] = node
        self._nodes = nodes

    def node(self, prop: Prop) -> Any:
        """The node itself, for hot loops that keep a bound method."""
        return self._nodes[prop]

    def get(self, prop: Prop) -> float:
        return float(self._nodes[prop].get_double_value())

    def set(self, prop: Prop, value: float) -> None:
        self._nodes[prop].set_double_value(float(value))
