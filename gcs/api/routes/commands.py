"""Command resource: formation, avoid, drop and fault-injection commands, their state, cancelling."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, status
from fastapi.concurrency import run_in_threadpool

from gcs.api.bodies import (
    AvoidCommand,
    CommandBody,
    DropCommand,
    FaultsCommand,
    FormationCommand,
    HoldCommand,
    RtlCommand,
)
from gcs.api.models import CommandAccepted, CommandDetail, CommandOut, PlanOut, RouteOut
from gcs.api.routes.common import CONFLICT, NOT_FOUND, TOO_LARGE, UNAUTHORIZED, UNPARSEABLE, RunnerDep
from gcs.api.routes.logs import command_logs
from gcs.auth import Authorized
from gcs.runner import CannotFlyYet
from gcs.state import GcsDep
from station.plans import CommandPlan, plan_of

router = APIRouter(prefix="/api/commands", tags=["commands"])
MAX_COMMAND_ID = 2**32 - 1  # the swarm bus carries command ids as u32
CommandId = Annotated[int, Path(ge=1, le=MAX_COMMAND_ID)]
_POST: dict[str, Any] = {
    "status_code": status.HTTP_202_ACCEPTED,
    "dependencies": [Authorized],
    "responses": {**UNAUTHORIZED, **TOO_LARGE, **UNPARSEABLE, **CONFLICT},
}


async def _accept(runner: RunnerDep, body: CommandBody) -> CommandAccepted:
    """Store and queue; the stored body is what the client gave (a faults command: only those keys)."""
    partial = isinstance(body, FaultsCommand)
    dumped = body.model_dump(
        mode="json", exclude_unset=partial, exclude_none=not partial, exclude={"preempt"}
    )
    preempt = bool(getattr(body, "preempt", False))
    try:
        record = await runner.submit(body.to_spec(), dumped, preempt=preempt)
    except CannotFlyYet as exc:
        raise HTTPException(status.HTTP_409_CONFLICT, str(exc)) from None
    return CommandAccepted.model_validate(record, from_attributes=True)


@router.post("/switch", **_POST)
@router.post("/formation", **_POST)
async def switch(body: FormationCommand, runner: RunnerDep) -> CommandAccepted:
    """Switch the swarm to a formation (the timeline's `switch`; `/formation` is the same route);
    queued behind the running command unless `preempt`."""
    return await _accept(runner, body)


@router.post("/avoid", **_POST)
async def avoid(body: AvoidCommand, gcs: GcsDep, runner: RunnerDep) -> CommandAccepted:
    """Cross an obstacle field in sub-formations, then reform; the map shows the obstacles."""
    accepted = await _accept(runner, body)
    gcs.overlay = {
        **gcs.overlay,  # the started scenario's geofence stays
        "area": body.area.model_dump(mode="json"),
        "obstacles": [o.model_dump(mode="json") for o in body.obstacles],
    }
    return accepted


@router.post("/drop", **_POST)
async def drop(body: DropCommand, runner: RunnerDep) -> CommandAccepted:
    """Take aircraft out of the swarm (drop-out handling); `at_s` counts from the posting."""
    return await _accept(runner, body)


@router.post("/faults", **_POST)
async def faults(body: FaultsCommand, runner: RunnerDep) -> CommandAccepted:
    """Change the bus's fault injection; keys not given stay as they are. Sent at once, it waits for
    no other command."""
    return await _accept(runner, body)


@router.post("/rtl", **_POST)
async def rtl(runner: RunnerDep, body: RtlCommand | None = None) -> CommandAccepted:
    """Bring every member home, circling its launch point on its own altitude layer. It preempts
    whatever runs and cancels what is queued; done when every member circles home."""
    return await _accept(runner, body or RtlCommand())


@router.post("/hold", **_POST)
async def hold(runner: RunnerDep, body: HoldCommand | None = None) -> CommandAccepted:
    """Every member circles where it is on its own altitude layer. It preempts whatever runs and
    cancels what is queued; done when every member circles."""
    return await _accept(runner, body or HoldCommand())


@router.get("", summary="Recent commands, newest first")
async def list_commands(gcs: GcsDep) -> list[CommandOut]:
    records = await run_in_threadpool(gcs.store.list_commands)
    return [CommandOut.model_validate(r, from_attributes=True) for r in records]


@router.get("/{command_id:int}", responses=NOT_FOUND)
async def get_command(command_id: CommandId, gcs: GcsDep, runner: RunnerDep) -> CommandDetail:
    """One command, the wall-clock interval it covers and where its members' tlogs of it are."""
    record = await run_in_threadpool(gcs.store.get_command, command_id)
    if record is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no command {command_id}")
    out = CommandOut.model_validate(record, from_attributes=True)
    interval, tlogs = command_logs(record, [a.id for a in gcs.settings.aircraft])
    separation = runner.separation_of(command_id)
    update: dict[str, Any] = {"interval": interval, "tlogs": tlogs}
    if separation is not None:
        update["separation"] = separation
    return CommandDetail.model_validate({**dict(out), **update})


@router.get("/{command_id:int}/plan", responses=NOT_FOUND)
async def get_plan(command_id: CommandId, gcs: GcsDep, runner: RunnerDep) -> PlanOut:
    """Every member's planned route and slot as its companion reported it (none before it plans;
    none either for a command from before this ground station started)."""
    record = await run_in_threadpool(gcs.store.get_command, command_id)
    if record is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no command {command_id}")
    tracked = runner.station.tracked(command_id)
    plan = plan_of(tracked) if tracked is not None else CommandPlan(command_id, (), None, ())
    return await run_in_threadpool(_plan_out, plan, gcs.turn_radius_m)


def _plan_out(plan: CommandPlan, turn_radius_m: float) -> PlanOut:
    """The plan with each route's flown path drawn (off the event loop: a big swarm has many)."""
    routes = [
        RouteOut(
            aircraft_id=r.aircraft_id,
            waypoints=list(r.waypoints),
            path=r.path(turn_radius_m),
            slot=r.slot,
            planned_arrival_s=r.planned_arrival_s,
        )
        for r in plan.routes
    ]
    return PlanOut(
        command_id=plan.command_id,
        members=list(plan.members),
        planned_arrival_s=plan.planned_arrival_s,
        turn_radius_m=turn_radius_m,
        routes=routes,
    )


@router.delete(
    "/{command_id:int}", dependencies=[Authorized], responses={**UNAUTHORIZED, **NOT_FOUND, **CONFLICT}
)
async def cancel_command(command_id: CommandId, gcs: GcsDep, runner: RunnerDep) -> CommandOut:
    """Cancel a queued command (`cancelled`); one already sent cannot be (409)."""
    record = await run_in_threadpool(gcs.store.get_command, command_id)
    if record is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no command {command_id}")
    error = await runner.cancel(command_id)
    if error is not None:
        raise HTTPException(status.HTTP_409_CONFLICT, error)
    cancelled = await run_in_threadpool(gcs.store.get_command, command_id)
    return CommandOut.model_validate(cancelled, from_attributes=True)
