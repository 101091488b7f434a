"""The autopilot: guidance (L1 lines, tangent-arc corners, circles), TECS, modes, mission store.

`core.Autopilot` is the pure state machine (modes, mission sequencing); `lateral` and `path`
turn geometry into lateral-acceleration demands, `tecs` turns height and airspeed demands
into pitch and throttle, `mission` validates and sequences items, `track` is the planner's
ideal-route model used to measure tracking. The inner loops run inside JSBSim
(jsbsim_models/systems/uav25-inner-loops.xml). See docs/autopilot.md.
"""
