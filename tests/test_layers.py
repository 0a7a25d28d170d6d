"""The import structure: packages and guide_env's layers only import downwards, with no cycles.

Imports are read from the source with ``ast``: module-level and function-level statements,
relative imports, and strings that name a module ("agents.learned:LearnedAgent", the argument
of ``importlib.import_module``). Importing ``a.b.c`` also runs the ``__init__`` of ``a`` and
``a.b``; those implicit imports are not edges of the graph.

Packages, from the bottom (a package imports only those below it):

    guide_env < baselines < agents < harness < guideinit < evaluate.py / train.py

Layers inside guide_env, from the bottom (a module imports only its own layer or those below):

    base        guide_env.paths, .jit, .numba_cache, .config, .versions (what each env id runs)
    maps        guide_env.maps.*
    geometry    guide_env.geometry.*
    crowd       guide_env.crowd.*
    perception  guide_env.perception.*
    robot       guide_env.robot, .actions, .driving, .waiting, .bodies (the robot's body)
    view        guide_env.view (what the world shows an agent; the world builds it)
    world       guide_env.world, .course, .world_of, .episode_kernel, .episode_report, .procedural,
                .domain (names parsed), .build (build_world)
    viz         guide_env.viz.* (drawing, recording, rendering: below the adapters)
    envs        guide_env (the package: registers the ids), guide_env.envs.* (the adapters)

A guide_env module in none of these layers fails the test: place it in the table.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("guide_env", "baselines", "agents", "harness", "guideinit")
SCRIPTS = ("evaluate", "train")
PACKAGE_ORDER = (*PACKAGES, *SCRIPTS)

# (layer name, modules or packages in it), from the bottom. "guide_env" itself matches only the
# package's own __init__; every other entry also matches the modules below it.
GUIDE_ENV_LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    (
        "base",
        (
            "guide_env.paths",
            "guide_env.jit",
            "guide_env.numba_cache",
            "guide_env.field_rules",
            "guide_env.config",
            "guide_env.versions",
        ),
    ),
    ("maps", ("guide_env.maps",)),
    ("geometry", ("guide_env.geometry",)),
    ("crowd", ("guide_env.crowd",)),
    ("perception", ("guide_env.perception",)),
    (
        "robot",
        (
            "guide_env.robot",
            "guide_env.actions",
            "guide_env.driving",
            "guide_env.waiting",
            "guide_env.bodies",
        ),
    ),
    ("view", ("guide_env.view",)),
    (
        "world",
        (
            "guide_env.world",
            "guide_env.course",
            "guide_env.world_of",
            "guide_env.episode_report",
            "guide_env.episode_kernel",
            "guide_env.procedural",
            "guide_env.domain",
            "guide_env.build",
        ),
    ),
    ("viz", ("guide_env.viz",)),
    ("envs", ("guide_env", "guide_env.envs")),
)

IMPORT_FUNCTIONS = {"import_module", "__import__", "find_spec"}
# "harness.json" names a file, not the module harness's attribute json
FILE_SUFFIXES = {"json", "yml", "yaml", "py", "csv", "zip", "txt", "md", "png", "pdf", "npz", "log"}
_MODULE_STRING = re.compile(r"[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)*(?::[A-Za-z_][\w.]*)?")


@dataclass(frozen=True)
class Edge:
    source: str
    target: str
    line: int
    kind: str  # "import", "function-level import" or "string"

    def __str__(self) -> str:
        return f"{self.source} -> {self.target} (line {self.line}, {self.kind})"


# ---- reading imports --------------------------------------------------------------------------


def discover_modules(root: Path = ROOT, packages: Iterable[str] = PACKAGES) -> dict[str, Path]:
    """Every module of the packages, by dotted name (a package by its own name)."""
    modules = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(parts)] = path
    return modules


def _resolve(name: str, known: set[str]) -> str | None:
    """The longest known module that ``name`` (a dotted path, maybe to an attribute) is in."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        candidate = ".".join(parts[:end])
        if candidate in known:
            return candidate
    return None


def _top_known(name: str, known: set[str]) -> str | None:
    """The module a reference names, or its top-level name if that is one of ours."""
    top = name.split(".")[0]
    if top not in PACKAGE_ORDER:
        return None
    return _resolve(name, known) or top


def _relative_base(module: str, is_package: bool, level: int) -> str:
    parts = module.split(".") if is_package else module.split(".")[:-1]
    return ".".join(parts[: len(parts) - (level - 1)])


def _function_nodes(tree: ast.AST) -> set[int]:
    """Ids of the nodes inside a function body (imports there run lazily)."""
    inside = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            inside.update(id(n) for n in ast.walk(node) if n is not node)
    return inside


def _string_targets(node: ast.AST, import_args: set[int]) -> str | None:
    if not (isinstance(node, ast.Constant) and isinstance(node.value, str)):
        return None
    text = node.value
    if not _MODULE_STRING.fullmatch(text):
        return None
    if id(node) in import_args:
        return text
    if ":" in text or ("." in text and text.rsplit(".", 1)[1] not in FILE_SUFFIXES):
        return text.split(":")[0]
    return None


def _import_call_args(tree: ast.AST) -> set[int]:
    args = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and node.args:
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            if name in IMPORT_FUNCTIONS:
                args.add(id(node.args[0]))
    return args


def _targets(node: ast.AST, module: str, is_package: bool, known: set[str]) -> Iterator[str]:
    if isinstance(node, ast.Import):
        for alias in node.names:
            yield alias.name
    elif isinstance(node, ast.ImportFrom):
        base = node.module or ""
        if node.level:
            prefix = _relative_base(module, is_package, node.level)
            base = f"{prefix}.{base}" if base else prefix
        for alias in node.names:
            submodule = f"{base}.{alias.name}"
            yield submodule if submodule in known else base


def imports_of_source(source: str, module: str, is_package: bool, known: set[str]) -> list[Edge]:
    """Edges from ``module`` to the project modules (or our top-level names) its source uses."""
    tree = ast.parse(source)
    lazy = _function_nodes(tree)
    import_args = _import_call_args(tree)
    edges = []
    for node in ast.walk(tree):
        kind = "function-level import" if id(node) in lazy else "import"
        names = list(_targets(node, module, is_package, known))
        text = _string_targets(node, import_args)
        if text is not None:
            names, kind = [text], "string"
        for name in names:
            target = _top_known(name, known)
            if target is not None and target != module:
                edges.append(Edge(module, target, getattr(node, "lineno", 0), kind))
    return sorted(set(edges), key=lambda e: (e.line, e.target))


def project_graph() -> dict[str, list[Edge]]:
    modules = discover_modules()
    known = set(modules)
    return {
        name: imports_of_source(path.read_text(), name, path.name == "__init__.py", known)
        for name, path in modules.items()
    }


# ---- the checks ------------------------------------------------------------------------------


def package_violations(graph: dict[str, list[Edge]]) -> list[Edge]:
    """Edges from a package to a package (or script) above it."""
    rank = {name: i for i, name in enumerate(PACKAGE_ORDER)}
    return [
        e
        for edges in graph.values()
        for e in edges
        if rank[e.target.split(".")[0]] > rank[e.source.split(".")[0]]
    ]


def guide_env_layer(module: str) -> int | None:
    """The index of a guide_env module's layer in GUIDE_ENV_LAYERS (None: not placed)."""
    best, best_len = None, -1
    for index, (_, entries) in enumerate(GUIDE_ENV_LAYERS):
        for entry in entries:
            exact_only = entry == "guide_env"
            matches = module == entry or (not exact_only and module.startswith(entry + "."))
            if matches and len(entry) > best_len:
                best, best_len = index, len(entry)
    return best


def upward_imports(
    graph: dict[str, list[Edge]], layer_of: Callable[[str], int | None]
) -> list[str]:
    """Edges to a higher layer, each with both layers named."""
    found = []
    for edges in graph.values():
        for e in edges:
            src, dst = layer_of(e.source), layer_of(e.target)
            if src is not None and dst is not None and dst > src:
                names = (GUIDE_ENV_LAYERS[src][0], GUIDE_ENV_LAYERS[dst][0])
                found.append(f"{e}: layer {names[0]} imports layer {names[1]}")
    return found


def find_cycles(graph: dict[str, list[Edge]]) -> list[list[Edge]]:
    """One cycle (as its edges) per strongly connected component of more than one module."""
    targets = {m: sorted({e.target for e in es if e.target in graph}) for m, es in graph.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in targets[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for module in sorted(graph):
        if module not in index:
            visit(module)
    return [_cycle_in(graph, set(c)) for c in sorted(components)]


def _cycle_in(graph: dict[str, list[Edge]], component: set[str]) -> list[Edge]:
    """A shortest cycle through the component's first module (breadth first)."""
    start = min(component)
    came_by: dict[str, Edge] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for module in frontier:
            for e in graph[module]:
                if e.target == start:
                    path = [e]
                    while path[0].source != start:
                        path.insert(0, came_by[path[0].source])
                    return path
                if e.target in component and e.target not in came_by:
                    came_by[e.target] = e
                    nxt.append(e.target)
        frontier = nxt
    raise AssertionError(f"no cycle through {start}")


def _describe(cycle: list[Edge]) -> str:
    return "\n    ".join(str(e) for e in cycle)


# ---- the tests -------------------------------------------------------------------------------


def test_the_packages_are_found():
    modules = discover_modules()
    for name in ("guide_env.envs.single", "guide_env.world", "baselines", "agents", "harness"):
        assert name in modules
    graph = project_graph()
    assert any(e.kind == "function-level import" for es in graph.values() for e in es)
    assert any(e.kind == "string" for es in graph.values() for e in es)


def test_packages_import_only_downwards():
    found = package_violations(project_graph())
    order = " < ".join(PACKAGE_ORDER)
    assert not found, f"imports of a higher package ({order}):\n" + "\n".join(map(str, found))


def test_no_import_cycles():
    cycles = find_cycles(project_graph())
    assert not cycles, "import cycles:\n  " + "\n  ".join(
        f"cycle {i + 1}:\n    {_describe(c)}" for i, c in enumerate(cycles)
    )


def test_every_guide_env_module_has_a_layer():
    unplaced = [m for m in discover_modules(packages=["guide_env"]) if guide_env_layer(m) is None]
    assert not unplaced, f"guide_env modules in no layer of GUIDE_ENV_LAYERS: {unplaced}"


def test_guide_env_layers_import_only_downwards():
    graph = {m: es for m, es in project_graph().items() if m.split(".")[0] == "guide_env"}
    found = upward_imports(graph, guide_env_layer)
    order = " < ".join(name for name, _ in GUIDE_ENV_LAYERS)
    assert not found, f"upward imports inside guide_env ({order}):\n" + "\n".join(found)


def test_the_scripted_agents_import_no_env_adapter():
    """The scripted agents take any env (through ``world_of``) but import none of its adapters;
    the drawing is below them by its layer."""
    found = [
        str(e)
        for m, es in project_graph().items()
        if m.split(".")[0] == "baselines"
        for e in es
        if e.target == "guide_env" or e.target.startswith("guide_env.envs")
    ]
    assert not found, "imports of an env adapter:\n" + "\n".join(found)


# ---- the checker itself catches what it should ---------------------------------------------

FAKE_MODULES = {
    "guide_env",
    "guide_env.config",
    "guide_env.maps",
    "guide_env.maps.model",
    "guide_env.crowd.a",
    "guide_env.crowd.b",
    "guide_env.world",
    "agents.learned",
}
FAKE_MAPS_SOURCE = '''
"""A maps module that reaches up."""
from guide_env.config import Config
from . import model


def later():
    from guide_env.world import GuidanceWorld
    import importlib
    return importlib.import_module("agents")


ENTRY = "agents.learned:LearnedAgent"
DOC = "agents are learned initiators"
'''


def test_reader_finds_function_level_and_string_imports():
    edges = imports_of_source(FAKE_MAPS_SOURCE, "guide_env.maps.draw", False, FAKE_MODULES)
    seen = {(e.target, e.kind) for e in edges}
    assert seen == {
        ("guide_env.config", "import"),
        ("guide_env.maps.model", "import"),
        ("guide_env.world", "function-level import"),
        ("agents", "string"),
        ("agents.learned", "string"),
    }


def test_checkers_catch_an_upward_import_and_a_cycle():
    def edge(src: str, dst: str) -> Edge:
        return Edge(src, dst, 1, "import")

    graph = {
        "guide_env.maps.model": [edge("guide_env.maps.model", "guide_env.world")],  # upward
        "guide_env.crowd.a": [edge("guide_env.crowd.a", "guide_env.crowd.b")],
        "guide_env.crowd.b": [
            edge("guide_env.crowd.b", "guide_env.crowd.a"),  # a cycle within one layer
            edge("guide_env.crowd.b", "guide_env.config"),
        ],
        "guide_env.world": [edge("guide_env.world", "guide_env.crowd.a")],
        "guide_env.config": [edge("guide_env.config", "agents.learned")],  # upward package
    }
    upward = upward_imports(graph, guide_env_layer)
    assert len(upward) == 1 and "layer maps imports layer world" in upward[0]
    cycles = find_cycles(graph)
    assert [[(e.source, e.target) for e in c] for c in cycles] == [
        [("guide_env.crowd.a", "guide_env.crowd.b"), ("guide_env.crowd.b", "guide_env.crowd.a")]
    ]
    assert package_violations(graph) == [edge("guide_env.config", "agents.learned")]


def test_layer_table_places_modules_by_longest_prefix():
    assert GUIDE_ENV_LAYERS[guide_env_layer("guide_env")][0] == "envs"
    assert GUIDE_ENV_LAYERS[guide_env_layer("guide_env.envs.single")][0] == "envs"
    assert GUIDE_ENV_LAYERS[guide_env_layer("guide_env.viz.draw")][0] == "viz"
    assert GUIDE_ENV_LAYERS[guide_env_layer("guide_env.maps.loader")][0] == "maps"
    assert guide_env_layer("guide_env.somewhere_new") is None  # the root matches only itself
