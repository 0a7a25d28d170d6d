"""The replay picture in the README (docs/results/replay.png): pi-Vt's episode 0 on domain II at
0.05 arrivals/s, opened in headless chromium at a moment the robot is switching to a target
(that target selected, the belief colouring on, the unguided twins shown).

    python docs/scripts/replay_screenshot.py [--out docs/results/replay.png]

Needs Debian's chromium (apt-get install chromium).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
from pathlib import Path

from guide_env.config import Config
from guide_env.viz.replay_page import write_replay
from harness.replay import record_key
from harness.sweep import EpisodeKey, SweepConfig

ROOT = Path(__file__).resolve().parents[2]
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--window-size=1300,760",
    "--virtual-time-budget=3000",
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "results" / "replay.png")
    args = parser.parse_args()
    chromium = shutil.which("chromium")
    if chromium is None:
        raise SystemExit("needs chromium: apt-get install chromium")
    key = EpisodeKey("vt", "II", 0.05, 0)
    config = SweepConfig(
        policies=("vt",), domains=("II",), inflows=(0.05,), seeds=1, world=Config()
    )
    recording, _ = record_key(key, config)
    switch = next(e for e in recording.events if e["kind"] == "initiate" and e["t"] > 250)
    moment = f"t={switch['t'] + 12:g}&colour=uncertain&ghosts=1&select={switch['target']}"
    with tempfile.TemporaryDirectory() as tmp:
        page = write_replay(recording, Path(tmp) / "episode.html")
        subprocess.run(
            [
                chromium,
                *FLAGS,
                f"--user-data-dir={tmp}/profile",
                f"--screenshot={args.out}",
                f"{page.as_uri()}#{moment}",
            ],
            check=True,
            capture_output=True,
        )
    print(f"{args.out} ({moment})")


if __name__ == "__main__":
    main()
