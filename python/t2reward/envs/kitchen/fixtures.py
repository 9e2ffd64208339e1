r"""Writes every kitchen task's affordance program into a directory (default
``crates/affordance/fixtures``), where ``t2reward affordance check`` and the Rust
side can read them:

    python -m t2reward.envs.kitchen.fixtures
    target/debug/t2reward affordance check --image 320x240 \
        --labels "top left burner,kettle" crates/affordance/fixtures/kitchen_kettle.py
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from .plan import fixture_name, program_file
from .tasks import TASK_NAMES


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m t2reward.envs.kitchen.fixtures", description=__doc__.splitlines()[0]
    )
    parser.add_argument("directory", type=Path, nargs="?", default=Path("crates/affordance/fixtures"))
    args = parser.parse_args(argv)
    for task in TASK_NAMES:
        (args.directory / fixture_name(task)).write_text(program_file(task))
    return 0


if __name__ == "__main__":
    sys.exit(main())
