"""The layering rule of docs/architecture.md, checked on the source: imports run one way.

    core  <-  simulation  <-  sitl
    core  <-  daemon
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# package -> packages it must never import (directly, at any depth of the module)
FORBIDDEN = {
    "usv_companion.core": ("usv_companion.simulation", "usv_companion.daemon", "usv_companion.vision",
                           "usv_companion.campaign", "usv_companion.config", "sitl", "yaml",
                           "pymavlink", "cv2", "matplotlib", "socket", "logging"),
    "usv_companion.simulation": ("sitl", "usv_companion.daemon", "usv_companion.vision", "pymavlink"),
    "usv_companion.daemon": ("sitl", "usv_companion.simulation", "usv_companion.campaign"),
    "usv_companion": ("sitl",),
}


def _module_name(path: Path, root: Path) -> str:
    rel = path.relative_to(root).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path, root: Path = ROOT) -> set[str]:
    """Absolute names of every module a file imports (relative imports resolved)."""
    tree = ast.parse(path.read_text(), str(path))
    me = _module_name(path, root)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            out.add(name)
            out.update(f"{name}.{a.name}" for a in node.names)
    return out


def _violations(package: str, forbidden: tuple, root: Path = ROOT) -> list[str]:
    folder = root.joinpath(*package.split("."))
    bad = []
    for f in sorted(folder.rglob("*.py")):
        for name in imports_of(f, root):
            if any(name == x or name.startswith(x + ".") for x in forbidden):
                bad.append(f"{f.relative_to(root).as_posix()} imports {name}")
    return bad


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_imports_run_one_way(package):
    assert _violations(package, FORBIDDEN[package]) == []


def test_the_checker_sees_a_violation(tmp_path):
    """The rule can fail: a core module importing sitl, or the daemon relatively, is reported."""
    core = tmp_path / "usv_companion" / "core"
    core.mkdir(parents=True)
    (core / "_layer_probe.py").write_text("from sitl.vehicle import Vehicle\nfrom ..daemon import runner\n")
    found = _violations("usv_companion.core", FORBIDDEN["usv_companion.core"], tmp_path)
    assert "usv_companion/core/_layer_probe.py imports sitl.vehicle" in found
    assert "usv_companion/core/_layer_probe.py imports usv_companion.daemon" in found


# --- the layer table of docs/architecture.md -------------------------------------------------
#: part -> the parts it may import (its own modules aside); `usv_companion.X` is a subpackage
#: or a top-level module. The table in docs/architecture.md is this one, row for row.
ALLOWED = {
    "usv_companion.core": set(),
    "usv_companion.paths": set(),
    "usv_companion.extras": set(),
    "usv_companion.scenario": {"usv_companion.core"},
    "usv_companion.plotting": {"usv_companion.core", "usv_companion.extras"},
    "usv_companion.mavlink": {"usv_companion.core"},
    "usv_companion.config": {"usv_companion.core", "usv_companion.scenario"},
    "usv_companion.simulation": {"usv_companion.core", "usv_companion.scenario"},
    "usv_companion.vision": {"usv_companion.core", "usv_companion.extras", "usv_companion.config"},
    "usv_companion.identify": {"usv_companion.core", "usv_companion.extras", "usv_companion.scenario",
                               "usv_companion.mavlink", "usv_companion.config", "usv_companion.simulation"},
    "usv_companion.campaign": {"usv_companion.core", "usv_companion.paths", "usv_companion.scenario",
                               "usv_companion.config", "usv_companion.simulation"},
    "usv_companion.daemon": {"usv_companion.core", "usv_companion.paths", "usv_companion.extras", "usv_companion.scenario",
                             "usv_companion.plotting", "usv_companion.mavlink", "usv_companion.config",
                             "usv_companion.vision", "usv_companion.identify"},
    "usv_companion.cli": {"usv_companion.core", "usv_companion.paths", "usv_companion.extras", "usv_companion.scenario",
                          "usv_companion.plotting", "usv_companion.mavlink", "usv_companion.config",
                          "usv_companion.simulation", "usv_companion.vision", "usv_companion.identify",
                          "usv_companion.campaign", "usv_companion.daemon"},
    "sitl": {"usv_companion.core", "usv_companion.extras", "usv_companion.scenario", "usv_companion.mavlink",
             "usv_companion.config", "usv_companion.simulation", "usv_companion.vision"},
}


def _part(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] == "sitl":
        return "sitl"
    if parts[0] == "usv_companion":
        return ".".join(parts[:2])
    return None


def part_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """part -> the other parts its modules import."""
    graph: dict[str, set[str]] = {}
    for top in ("usv_companion", "sitl"):
        for f in sorted((root / top).rglob("*.py")):
            me = _part(_module_name(f, root))
            if me is None or me == "usv_companion":          # the package's own __init__
                continue
            graph.setdefault(me, set()).update(
                p for p in (_part(n) for n in imports_of(f, root)) if p and p != me and p != "usv_companion")
    return graph


def test_every_part_imports_only_what_the_layer_table_allows():
    graph = part_graph()
    assert sorted(graph) == sorted(ALLOWED), "a new part: give it a row in ALLOWED and in docs/architecture.md"
    extra = {p: sorted(graph[p] - ALLOWED[p]) for p in graph if graph[p] - ALLOWED[p]}
    assert extra == {}


def test_the_layer_table_has_no_cycle():
    done: set[str] = set()

    def visit(p: str, path: tuple[str, ...]):
        assert p not in path, " -> ".join(path + (p,))
        if p not in done:
            for q in ALLOWED[p]:
                visit(q, path + (p,))
            done.add(p)

    for p in ALLOWED:
        visit(p, ())


def test_docs_architecture_table_is_the_layer_table():
    rows, layer = {}, {}
    for line in (ROOT / "docs" / "architecture.md").read_text().splitlines():
        cells = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
        if len(cells) >= 3 and cells[0] in ALLOWED:
            layer[cells[0]] = int(cells[1])
            rows[cells[0]] = {c.strip().strip("`") for c in cells[2].split(",") if c.strip() not in ("", "nothing")}
    short = {p: {q.replace("usv_companion.", "") for q in v} for p, v in ALLOWED.items()}
    assert rows == short
    assert [(p, q) for p in ALLOWED for q in ALLOWED[p] if layer[q] >= layer[p]] == []     # only downward
