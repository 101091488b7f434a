"""`python -m swarm` is the `swarm` console script."""

from swarm.cli import main

main()
