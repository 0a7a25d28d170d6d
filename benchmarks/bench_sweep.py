"""Wall time of the full default sweep: 4 policies x 3 domains x 3 inflows x 10 seeds.

Runs ``python evaluate.py`` with its defaults into a fresh temporary folder (so nothing is
resumed) with all cores, after one short warm-up run that compiles the kernels and builds the
geometry caches. The last line is one JSON object.

    python benchmarks/bench_sweep.py
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run(*args: str, out: Path) -> float:
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, str(ROOT / "evaluate.py"), *args, "--out", str(out)],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    return time.perf_counter() - start


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        run("--domain", "all", "--seeds", "1", "--duration", "30", out=Path(tmp) / "warm")
        wall = run(out=Path(tmp) / "sweep")
    print(f"full default sweep: {wall:.1f} s")
    print(json.dumps({"table1_sweep_s": round(wall, 1)}))


if __name__ == "__main__":
    main()
