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
