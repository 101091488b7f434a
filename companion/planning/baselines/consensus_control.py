"""Baseline (Table 6): classical consensus formation control, the continuous protocol discretised.

Each UAV runs eq. 2-4 of the paper with reference offsets: at every step (one communication
round) it receives its neighbours' positions and forms the consensus correction

    e_i = sum_j a_ij ((x_j - x_i) - (r_j - r_i)) / sum_j a_ij

and wants the velocity V u(g) + K e_i (the formation moving on at speed V on heading g). A
fixed-wing cannot change speed here, so the wanted velocity is turned into a heading: its
direction when it is at least V long, else that direction rotated by acos(|v| / V) toward the
side the correction points to (weaving, so that the progress along it is |v|), a side being
kept at least hold_s so the weave does not chatter. The heading turns at most V / R rad/s,
positions advance V dt. Rounds are counted until the formation error
(translation-fit, as everywhere) is within the tolerance.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from companion.planning.consensus import BoolArray, link_mask
from companion.planning.formations import formation_error
from companion.planning.geometry import unit, wrap_deg
from companion.planning.types import FloatArray, Kinematics


@dataclass(frozen=True, slots=True)
class ControlRun:
    """Rounds (steps) to the tolerance (None: not reached), max error per step, final state."""

    rounds_to_tol: int | None
    error_max_m: FloatArray
    positions_xy: FloatArray
    headings_deg: FloatArray


def consensus_correction(x: FloatArray, r: FloatArray, mask: BoolArray) -> FloatArray:
    """e_i of eq. 4 for every UAV (zero for a UAV that heard nobody)."""
    a = mask.astype(float)
    z = x - r
    deg = a.sum(axis=1, keepdims=True)
    return np.where(deg > 0, (a @ z - deg * z) / np.maximum(deg, 1.0), 0.0)


def heading_command_deg(wanted: FloatArray, side: FloatArray, speed_mps: float) -> FloatArray:
    """Heading that realises the wanted velocity at constant speed: its direction, rotated by the
    weave angle acos(|v| / V) to `side` (+1 right, -1 left) when |v| < V."""
    mag = np.hypot(wanted[:, 0], wanted[:, 1])
    base = np.degrees(np.arctan2(wanted[:, 0], wanted[:, 1]))
    weave = np.degrees(np.arccos(np.clip(mag / speed_mps, 0.0, 1.0)))
    return (base + side * weave) % 360.0


def weave_side(
    side: FloatArray, lateral_mps: FloatArray, held_s: FloatArray, hold_s: float, deadband_mps: float
) -> tuple[FloatArray, FloatArray]:
    """Weave to the side the correction across the track points to, but keep a side at least
    hold_s (or while the correction is within the deadband): no chatter between the two weaving
    headings, and no residual error once the correction has settled. Returns (side, held_s)."""
    flip = (side * lateral_mps < -deadband_mps) & (held_s >= hold_s)
    return np.where(flip, -side, side), np.where(flip, 0.0, held_s)


def run_consensus_control(
    positions_xy: FloatArray,
    headings_deg: FloatArray,
    slots_xy: FloatArray,
    heading_deg: float,
    kin: Kinematics,
    losses: Sequence[float],
    rng: np.random.Generator,
    gain_per_s: float = 0.1,
    step_s: float = 0.2,
    tol_m: float = 1.0,
    max_rounds: int = 20000,
    deadband_mps: float = 0.0,
    hold_s: float = 10.0,
    model: Literal["fixed_wing", "integrator"] = "fixed_wing",
) -> ControlRun:
    """Run the discretised protocol until the formation error is within tol_m.

    losses[k] is the link failure rate at step k (the last value repeats). model="integrator" is
    eq. 2 as printed (x' = u: any speed, any turn), a reference for what the paper's baseline
    could do without the fixed-wing constraints.
    """
    x = np.array(positions_xy, dtype=float)
    psi = np.array(headings_deg, dtype=float) % 360.0
    r = np.asarray(slots_xy, dtype=float)
    n = len(x)
    if r.shape != x.shape or psi.shape != (n,):
        raise ValueError("positions, headings and slots must describe the same n UAVs")
    max_step_deg = np.degrees(kin.speed_mps / kin.turn_radius_m * step_s)
    drift = kin.speed_mps * unit(heading_deg)
    side = np.ones(n)
    held = np.zeros(n)
    errors = []
    hit: int | None = None
    for k in range(max_rounds):
        mask = link_mask(n, rng, losses[min(k, len(losses) - 1)])
        corr = gain_per_s * consensus_correction(x, r, mask)
        wanted = drift + corr
        if model == "integrator":
            x = x + step_s * wanted
            psi = np.degrees(np.arctan2(wanted[:, 0], wanted[:, 1])) % 360.0
        else:
            lateral = corr @ unit(heading_deg + 90.0)  # m/s to the right of the formation heading
            side, held = weave_side(side, lateral, held + step_s, hold_s, deadband_mps)
            cmd = heading_command_deg(wanted, side, kin.speed_mps)
            psi = (psi + np.clip(wrap_deg(cmd - psi), -max_step_deg, max_step_deg)) % 360.0
            x = x + kin.speed_mps * step_s * unit(psi)
        errors.append(float(formation_error(x, r).max()))
        if errors[-1] <= tol_m:
            hit = k + 1
            break
    return ControlRun(hit, np.array(errors), x, psi)
