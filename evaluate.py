"""Evaluate guidance-initiation policies: ``python evaluate.py --policy now vt ppo:II``.

The checkout's caller of the installed ``guideinit evaluate`` (``harness/evaluate_command.py``,
where the options are described; ``python evaluate.py --help`` lists them).
"""

from __future__ import annotations

import sys

from harness import evaluate_command


def main(argv: list[str] | None = None) -> int:
    return evaluate_command.main(argv, prog="python evaluate.py")


if __name__ == "__main__":
    sys.exit(main())
