"""The ``guideinit`` command: ``guideinit evaluate``, ``train``, ``replay`` and ``dataset``.

Installed with the package (a console script; ``python -m guideinit`` runs the same). Each
subcommand takes the options of its module (:mod:`harness.evaluate_command`,
:mod:`harness.train_command`, :mod:`harness.replay`, :mod:`harness.dataset`); ``guideinit
SUBCOMMAND --help`` lists them.
"""

from __future__ import annotations

import importlib
import sys

from guide_env import __version__

# subcommand: (module with main(argv, prog), what it does)
SUBCOMMANDS = {
    "evaluate": ("harness.evaluate_command", "run policies over domains, inflows and seeds"),
    "train": ("harness.train_command", "train a learned initiator (needs guideinit[rl])"),
    "replay": ("harness.replay", "write one episode as an HTML page to watch"),
    "dataset": ("harness.dataset", "record a policy's episodes as a Minari dataset for offline RL"),
}


def usage() -> str:
    """What ``guideinit`` with no subcommand (or ``--help``) prints."""
    width = max(map(len, SUBCOMMANDS))
    lines = [f"  {name:<{width}}  {text}" for name, (_, text) in SUBCOMMANDS.items()]
    return (
        "usage: guideinit {" + ",".join(SUBCOMMANDS) + "} [options]\n\n"
        "subcommands:\n" + "\n".join(lines) + "\n\n"
        "guideinit SUBCOMMAND --help lists its options; guideinit --version prints the version."
    )


def main(argv: list[str] | None = None) -> int:
    """Run the subcommand ``argv[0]`` with the rest of ``argv``; return its exit code."""
    args = sys.argv[1:] if argv is None else list(argv)
    if not args:
        print(usage(), file=sys.stderr)
        return 2
    if args[0] in ("-h", "--help"):
        print(usage())
        return 0
    if args[0] == "--version":
        print(f"guideinit {__version__}")
        return 0
    name = args[0]
    if name not in SUBCOMMANDS:
        print(f"guideinit: error: unknown subcommand {name!r}\n\n{usage()}", file=sys.stderr)
        return 2
    try:
        module = importlib.import_module(SUBCOMMANDS[name][0])
    except ImportError as exc:  # an extra that is not installed: torch for train
        print(
            f"guideinit {name}: error: {exc.name or exc} is not installed: "
            f"pip install 'guideinit[rl]' (torch first: see the README)",
            file=sys.stderr,
        )
        return 2
    return module.main(args[1:], prog=f"guideinit {name}")
