"""The names of commands and of their states: one enum each, the same name everywhere.

A command's kind is what the scenario timeline calls `command`, what the bus `Command`
carries, what the ground station stores and what REST returns as `kind`; `start` is the
ground station's own record of a started scenario and never goes on the bus. A command's
state is the ground station's view of it (one terminal state each); a member's progress
status is what one companion reports about it. All are `StrEnum`s, so they compare equal to,
and serialise as, their plain names.
"""

from __future__ import annotations

from enum import StrEnum


class CommandKind(StrEnum):
    ASSEMBLE = "assemble"
    SWITCH = "switch"  # to another formation (REST: POST /api/commands/formation or /switch)
    AVOID = "avoid"
    DROP = "drop"
    FAULTS = "faults"
    RTL = "rtl"  # every member home, circling on its own altitude layer; preempts
    HOLD = "hold"  # every member circles where it is, on its own layer; preempts
    START = "start"  # a started scenario: its timeline's commands run under it


BUS_KINDS: frozenset[CommandKind] = frozenset(CommandKind) - {CommandKind.START}


class CommandState(StrEnum):
    QUEUED = "queued"  # behind another command
    SENT = "sent"
    PLANNING = "planning"
    EXECUTING = "executing"
    DONE = "done"
    FAILED = "failed"  # with a reason
    SUPERSEDED = "superseded"  # a later command with preempt replaced it
    CANCELLED = "cancelled"  # taken out while queued


TERMINAL_STATES: frozenset[CommandState] = frozenset(
    {CommandState.DONE, CommandState.FAILED, CommandState.SUPERSEDED, CommandState.CANCELLED}
)


class ProgressStatus(StrEnum):
    """One member's status on a command, in the order it advances (then `failed` at any point)."""

    ACCEPTED = "accepted"
    PLANNING = "planning"
    EXECUTING = "executing"
    DONE = "done"
    FAILED = "failed"


PROGRESS_ORDER: tuple[ProgressStatus, ...] = (
    ProgressStatus.ACCEPTED,
    ProgressStatus.PLANNING,
    ProgressStatus.EXECUTING,
    ProgressStatus.DONE,
)
