"""Swarm-level tooling: scenario schema, the `swarm` CLI, local launcher, lockstep runtime, reports."""
