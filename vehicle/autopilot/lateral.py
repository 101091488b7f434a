"""Lateral guidance: lateral-acceleration demands that follow a line or a circle.

Ground-velocity based (so it flies the ground track in wind), in the local plane (x east,
y north). Accelerations are "to the right" of the ground track, m/s^2, positive turns right.
- `line`: ArduPlane-style L1 on the infinite line through A and B, with the L1 distance
  (1/pi) * damping * period * groundspeed and gain 4 * damping^2.
- `circle`: centripetal feed-forward Vt^2/R plus a PD on the radius error whose gains equal
  the small-angle L1 gains (same period and damping); the radius error is clamped to the L1
  distance; outside the circle an L1 capture toward the centre takes over whenever it asks
  for the gentler turn (ArduPlane's switch-over), so a distant circle is not orbited.
Pure functions; no state, no allocation beyond the returned tuple.
"""

from __future__ import annotations

import math

GRAVITY_MPS2 = 9.80665
_HALF_PI = 0.5 * math.pi
_MIN_GROUNDSPEED_MPS = 5.0


def line(
    x_m: float,
    y_m: float,
    ve_mps: float,
    vn_mps: float,
    ax_m: float,
    ay_m: float,
    ux: float,
    uy: float,
    period_s: float,
    damping: float,
) -> tuple[float, float]:
    """(lateral accel right m/s^2, cross-track left m) to follow the line through A along unit u."""
    vg = max(math.hypot(ve_mps, vn_mps), _MIN_GROUNDSPEED_MPS)
    l1 = vg * period_s * damping / math.pi
    xtrack_left = ux * (y_m - ay_m) - uy * (x_m - ax_m)
    chi_left = math.atan2(ux * vn_mps - uy * ve_mps, ux * ve_mps + uy * vn_mps)
    ratio = xtrack_left / l1
    ratio = 1.0 if ratio > 1.0 else -1.0 if ratio < -1.0 else ratio
    eta = chi_left + math.asin(ratio)
    eta = _HALF_PI if eta > _HALF_PI else -_HALF_PI if eta < -_HALF_PI else eta
    return 4.0 * damping * damping * vg * vg / l1 * math.sin(eta), xtrack_left


def circle(
    x_m: float,
    y_m: float,
    ve_mps: float,
    vn_mps: float,
    cx_m: float,
    cy_m: float,
    radius_m: float,
    clockwise: bool,
    period_s: float,
    damping: float,
) -> tuple[float, float]:
    """(lateral accel right m/s^2, radius error m, positive outside) to fly a circle."""
    dx = x_m - cx_m
    dy = y_m - cy_m
    dist = math.hypot(dx, dy)
    vg = max(math.hypot(ve_mps, vn_mps), _MIN_GROUNDSPEED_MPS)
    l1 = vg * period_s * damping / math.pi
    if dist < 1e-6:
        return 0.0, -radius_m
    inv = 1.0 / dist
    v_out = (ve_mps * dx + vn_mps * dy) * inv
    # speed along the circle in the commanded direction (cw tangent is (dy, -dx)/dist)
    v_tan = (ve_mps * dy - vn_mps * dx) * inv
    if not clockwise:
        v_tan = -v_tan
    error = dist - radius_m
    clamped = l1 if error > l1 else -l1 if error < -l1 else error
    k = 4.0 * damping * damping
    a_center = k * vg * vg / (l1 * l1) * clamped + k * vg / l1 * v_out
    if v_tan > 0.0:
        a_center += v_tan * v_tan / radius_m
    if error > 0.0:
        # outside: L1 capture toward the centre when it asks for the gentler turn (ArduPlane's
        # switch-over), so a distant circle is approached directly, not orbited
        to_left = ve_mps * (-dy) - vn_mps * (-dx)
        eta = math.atan2(-to_left, -(ve_mps * dx + vn_mps * dy))
        eta = _HALF_PI if eta > _HALF_PI else -_HALF_PI if eta < -_HALF_PI else eta
        a_cap = k * vg * vg / l1 * math.sin(eta)
        a_cap_dir = a_cap if clockwise else -a_cap
        if a_cap_dir < a_center:
            a_center = a_cap_dir
    return (a_center if clockwise else -a_center), error


def bank_for_accel_rad(accel_right_mps2: float, limit_rad: float) -> float:
    """Coordinated-turn bank angle for a lateral acceleration, clipped to +-limit."""
    bank = math.atan(accel_right_mps2 / GRAVITY_MPS2)
    return limit_rad if bank > limit_rad else -limit_rad if bank < -limit_rad else bank
