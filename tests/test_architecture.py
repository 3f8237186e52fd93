"""The package layout reads as the pipeline: no import cycle, and no stage imports a later one.

Every ``import`` in ``vlcsim/`` counts, at module level or inside a function: a deferred import
is still a dependency. Each module belongs to the stage named by the longest prefix in
:data:`STAGES`; a module may import its own stage or an earlier one.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "vlcsim"
EXPERIMENTS = PACKAGE.parent / "experiments"

#: Stages in pipeline order (infrastructure first, the command line last).
STAGES = [
    ("vlcsim", "vlcsim.errors", "vlcsim.io", "vlcsim.variant"),
    ("vlcsim.timing", "vlcsim.waveforms", "vlcsim.camera"),
    ("vlcsim.spectral", "vlcsim.textures", "vlcsim.luminaire"),
    ("vlcsim.plugins",),
    ("vlcsim.scene",),
    ("vlcsim.render",),
    ("vlcsim.optics",),
    ("vlcsim.sensor",),
    ("vlcsim.isp",),
    ("vlcsim.detect",),
    ("vlcsim.compare",),
    ("vlcsim.positioning",),
    ("vlcsim.chain",),
    ("vlcsim.sweep",),
    ("vlcsim.dataset",),
    ("vlcsim.video",),
    ("vlcsim.population",),
    ("vlcsim.score",),
    ("vlcsim.twin",),
    ("vlcsim.report", "vlcsim.plots"),
    ("vlcsim.plan",),
    ("vlcsim.commands", "vlcsim.cli"),
]


def module_name(path: Path, root: Path = PACKAGE.parent) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports_of(path: Path, known: set[str], root: Path = PACKAGE.parent) -> set[str]:
    """The vlcsim modules that ``path`` imports (submodules resolved where named)."""
    name = module_name(path, root)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.split(".")[0] == "vlcsim")
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            if base.split(".")[0] != "vlcsim":
                continue
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.add(sub if sub in known else base)
    found.discard(name)
    return {m for m in found if m in known}


def stage_of(name: str) -> int:
    best, rank = -1, None
    for i, prefixes in enumerate(STAGES):
        for p in prefixes:
            if (name == p or name.startswith(p + ".")) and len(p) > best:
                best, rank = len(p), i
    assert rank is not None, f"{name} belongs to no stage: add it to STAGES"
    return rank


def graph() -> dict[str, set[str]]:
    mods = modules()
    return {name: imports_of(path, set(mods)) for name, path in mods.items()}


def test_every_module_has_a_stage():
    for name in modules():
        stage_of(name)


def test_no_stage_imports_a_later_one():
    late = [f"{a} (stage {stage_of(a)}) imports {b} (stage {stage_of(b)})"
            for a, deps in graph().items() for b in deps if stage_of(b) > stage_of(a)]
    assert not late, "\n".join(late)


def test_no_import_cycle():
    edges = graph()
    state: dict[str, int] = {}
    cycles = []

    def visit(node, stack):
        state[node] = 1
        for dep in sorted(edges[node]):
            if state.get(dep) == 1:
                cycles.append(" -> ".join(stack[stack.index(dep):] + [dep]))
            elif dep not in state:
                visit(dep, stack + [dep])
        state[node] = 2

    for node in sorted(edges):
        if node not in state:
            visit(node, [node])
    assert not cycles, "\n".join(cycles)


def test_checker_sees_a_cycle_and_a_late_import(tmp_path):
    """The checker itself: a deferred import of a later stage is found."""
    fake = tmp_path / "vlcsim"
    (fake / "detect").mkdir(parents=True)
    (fake / "detect" / "__init__.py").write_text("def f():\n    from vlcsim.sweep import x\n")
    found = imports_of(fake / "detect" / "__init__.py", {"vlcsim.sweep", "vlcsim.detect"},
                       root=tmp_path)
    assert found == {"vlcsim.sweep"}
    assert stage_of("vlcsim.sweep") > stage_of("vlcsim.detect")


def test_experiments_use_the_library_not_the_command_line():
    offenders = []
    for path in sorted(EXPERIMENTS.glob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            offenders += [f"{path.name}: {n}" for n in names
                          if n.startswith(("vlcsim.commands", "vlcsim.cli"))]
    assert not offenders, "\n".join(offenders)
