"""The house rules, read from the code's imports (Python's ``ast`` over ``src/demcal``).

1. No import cycles between modules (a strongly connected component of the import graph
   with more than one module is a cycle).
2. Nothing imports upward. The floors, top to bottom (docs/design.md, "The house"):

   5. ``cli``, ``serve`` (and ``demcal.__main__``)
   4. ``calibrate``
   3. ``scenes``
   2. ``config``
   1. ``dem``, ``aor``, ``doe``, ``moisture``
   0. the leaf modules: ``errors``, ``jsonio``, ``resources``, the package's own
      ``__init__`` and any other top-level single module (a new one lands here unless
      :data:`FLOORS` says otherwise)

   A module may import its own floor and the floors below. Packages on floor 1 are
   siblings and must not import one another (``scenes`` is where they meet), except the
   pairs in :data:`SIBLING_IMPORTS`. A module whose floor is not its package's is listed
   in :data:`MODULE_FLOORS` with the reason.

Every import counts: at module level, inside functions (a lazy import is still an arrow)
and under ``if TYPE_CHECKING``. ``from a.b import c`` is an arrow to ``a.b.c`` when that is a
module, else to ``a.b``; a package's ``__init__`` is the module named by the package.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "demcal"

#: Floor of each top-level name under demcal (higher imports lower). Top-level single
#: modules not listed are leaves (floor 0).
FLOORS: dict[str, int] = {
    "cli": 5, "serve": 5, "__main__": 5,
    "calibrate": 4,
    "scenes": 3,
    "config": 2,
    "dem": 1, "aor": 1, "doe": 1, "moisture": 1,
    "errors": 0, "jsonio": 0, "resources": 0,
}
#: Modules on another floor than their package's. ``config/base.py`` is the strict file
#: reading (StrictModel, read_toml, check_readable_file, one-line validation errors) that
#: ``doe`` uses too; it imports only ``errors``, so it is a leaf in the config package.
MODULE_FLOORS: dict[str, int] = {"demcal.config.base": 0}
#: Floor-1 sibling imports that are allowed: (importer, imported) top-level names.
#: ``moisture`` reads its data with ``doe.tables.read_csv`` (the one CSV reader).
SIBLING_IMPORTS: frozenset[tuple[str, str]] = frozenset({("moisture", "doe")})

def module_files(src: Path = SRC) -> dict[str, Path]:
    """Module name → file, for every ``.py`` under ``src/demcal``."""
    out = {}
    for p in sorted((src / PACKAGE).rglob("*.py")):
        parts = list(p.relative_to(src).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


@functools.lru_cache(maxsize=4)
def import_graph(src: Path = SRC) -> dict[str, frozenset[str]]:
    """Module → the demcal modules it imports (anywhere in its file)."""
    files = module_files(src)
    graph: dict[str, set[str]] = {m: set() for m in files}
    for mod, path in files.items():
        is_pkg = path.name == "__init__.py"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(mod, is_pkg, node)
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    targets.append(sub if sub in files else base)
            for t in targets:
                if t != PACKAGE and not t.startswith(PACKAGE + "."):
                    continue
                while t not in files and "." in t:       # import a.b.c where c is a name
                    t = t.rsplit(".", 1)[0]
                if t in files and t != mod:
                    graph[mod].add(t)
    return {m: frozenset(t) for m, t in graph.items()}


def cycles(graph) -> list[frozenset[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[frozenset[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = set()
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.add(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(frozenset(comp))
    return out


def top_name(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def floor(module: str) -> int:
    if module in MODULE_FLOORS:
        return MODULE_FLOORS[module]
    return FLOORS.get(top_name(module), 0)


def climbs(graph) -> set[tuple[str, str]]:
    """Arrows that go up a floor, or across floor 1 between sibling packages."""
    bad = set()
    for a, targets in graph.items():
        for b in targets:
            fa, fb = floor(a), floor(b)
            ta, tb = top_name(a), top_name(b)
            sibling = (fa == fb == 1 and ta != tb and (ta, tb) not in SIBLING_IMPORTS)
            if fb > fa or sibling:
                bad.add((a, b))
    return bad


# ------------------------------------------------------------------------------ tests


def test_the_graph_sees_known_arrows():
    """The parser finds module-level, lazy and relative imports (checked on arrows that
    exist in the code)."""
    g = import_graph()
    assert "demcal.errors" in g["demcal"]                        # from demcal.errors import ...
    assert "demcal.dem.forces" in g["demcal.dem.slots"]          # lazy, inside a function
    assert "demcal.dem.submodels.base" in g["demcal.dem.submodels.normal_hertz"]
    assert "demcal.cli" in g["demcal.__main__"]
    assert len(g) > 60


def test_cycle_finder_on_a_hand_made_graph():
    g = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": {"e"}, "e": {"d"}, "f": {"a"}}
    assert sorted(map(sorted, cycles(g))) == [["a", "b", "c"], ["d", "e"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_every_top_level_name_has_a_floor():
    """A new package must be given its floor in FLOORS; a new single module is a leaf."""
    files = module_files()
    packages = {top_name(m) for m, p in files.items()
                if len(m.split(".")) > 1 and (p.name == "__init__.py" or len(m.split(".")) > 2)}
    assert packages - set(FLOORS) == set(), "give the new package a floor in FLOORS"


def test_no_import_cycles():
    found = cycles(import_graph())
    assert found == [], "import cycles: " + "; ".join(" ↔ ".join(sorted(c)) for c in found)


def test_nothing_imports_upward():
    found = sorted(climbs(import_graph()))
    assert found == [], "upward or sibling imports: " + "; ".join(
        f"{a} (floor {floor(a)}) → {b} (floor {floor(b)})" for a, b in found)


def test_the_engine_has_no_cycle():
    """demcal.dem: declaring a sub-model (submodels/base.py) is apart from assembling the
    kernels (slots.py), so the 17-module circle is gone."""
    dem = [c for c in cycles(import_graph()) if any(m.startswith("demcal.dem") for m in c)]
    assert dem == []
