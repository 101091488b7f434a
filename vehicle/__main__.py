"""`python -m vehicle --id I ...`: run one aircraft live on MAVLink 2 (see vehicle.cli)."""

from __future__ import annotations

import sys

from vehicle.cli import main

if __name__ == "__main__":
    sys.exit(main())
