"""Small modules and functions: every source file outside tests/ at most 400 lines, every
function (methods and nested functions included) at most 80 lines from ``def`` to its end, both
as the formatter lays them out: ``ruff format`` leaves the tree unchanged, and a line packed by
hand against it (``# fmt: skip``, ``# fmt: off``) is rare."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SOURCE_DIRS = ("guide_env", "baselines", "agents", "harness", "benchmarks", "docs/scripts")
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 80
MAX_FORMAT_EXEMPTIONS = 20  # where a table or a compiled signature reads better packed
EXEMPTIONS = ("# fmt: skip", "# fmt: off")


def source_files(root: Path = ROOT) -> list[Path]:
    """The packages, the benchmark and docs scripts, and the top-level scripts."""
    files = sorted(root.glob("*.py"))
    for folder in SOURCE_DIRS:
        files += sorted(p for p in (root / folder).rglob("*.py") if "__pycache__" not in p.parts)
    return files


def function_lengths(source: str) -> list[tuple[str, int, int]]:
    """(qualified name, first line, lines) of every function in the source."""
    found = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            name = prefix
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                name = f"{prefix}{child.name}."
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                lines = child.end_lineno - child.lineno + 1
                found.append((name[:-1], child.lineno, lines))
            visit(child, name)

    visit(ast.parse(source), "")
    return found


def _report(offenders: list[tuple[int, str]], what: str, limit: int) -> str:
    rows = "\n".join(f"  {n:5d}  {where}" for n, where in sorted(offenders, reverse=True))
    return f"{len(offenders)} {what} over {limit} lines:\n{rows}"


def test_the_sources_are_found():
    names = {p.relative_to(ROOT).as_posix() for p in source_files()}
    for expected in ("evaluate.py", "train.py", "guide_env/envs/single.py", "harness/sweep.py"):
        assert expected in names
    assert not any(n.startswith("tests/") for n in names)


def test_no_module_over_400_lines():
    offenders = []
    for path in source_files():
        n = len(path.read_text().splitlines())
        if n > MAX_MODULE_LINES:
            offenders.append((n, path.relative_to(ROOT).as_posix()))
    assert not offenders, _report(offenders, "modules", MAX_MODULE_LINES)


def test_no_function_over_80_lines():
    offenders = []
    for path in source_files():
        rel = path.relative_to(ROOT).as_posix()
        for name, line, n in function_lengths(path.read_text()):
            if n > MAX_FUNCTION_LINES:
                offenders.append((n, f"{rel}:{line} {name}"))
    assert not offenders, _report(offenders, "functions", MAX_FUNCTION_LINES)


def test_function_lengths_count_methods_and_nested_functions():
    source = "class A:\n    def f(self):\n        def g():\n            pass\n\n        return g\n"
    assert function_lengths(source) == [("A.f", 2, 5), ("A.f.g", 3, 2)]


def test_the_formatter_owns_the_layout():
    proc = subprocess.run(
        [sys.executable, "-m", "ruff", "format", "--check", "--diff", str(ROOT)],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, f"ruff format would change the tree:\n{proc.stdout[-4000:]}"
    exempt = [
        f"{path.relative_to(ROOT).as_posix()}:{number}"
        for path in source_files()
        for number, line in enumerate(path.read_text().splitlines(), start=1)
        if any(marker in line for marker in EXEMPTIONS)
    ]
    assert len(exempt) <= MAX_FORMAT_EXEMPTIONS, "lines laid out by hand:\n" + "\n".join(exempt)
