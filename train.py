"""Train a learned guidance initiator: ``python train.py --domain II --inflow 0.05 --out runs/ii``.

The checkout's caller of the installed ``guideinit train`` (``harness/train_command.py``, where
the run folder is described; ``python train.py --help`` lists the options).
"""

from __future__ import annotations

import sys

from harness import train_command


def main(argv: list[str] | None = None) -> int:
    return train_command.main(argv, prog="python train.py")


if __name__ == "__main__":
    sys.exit(main())
