"""The autopilot: guidance (L1 lateral, TECS longitudinal), inner loops, modes, mission store."""
