"""The architecture's rules: the core imports no job package and no heavy library, no job
imports another, and no module imports itself back through a circle (docs/architecture.md)."""

from __future__ import annotations

import ast
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
JOBS = {"synth", "annotate", "pipeline"}
PACKAGES = ("s3dsg", *sorted(JOBS))


def _modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the core and the jobs."""
    out = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def _imports(module: str, path: Path, known: dict[str, Path]) -> Iterator[tuple[int, str]]:
    """(line, imported module) for every import in the file, lazy and type-only ones included.

    `from pkg import sub` where `pkg.sub` is a module depends on `pkg.sub`; a name taken from a
    package depends on the package's `__init__`. Relative imports are resolved.
    """
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                here = module.split(".")[: None if path.name == "__init__.py" else -1]
                here = here[: len(here) - node.level + 1]
                base = ".".join([*here, *([node.module] if node.module else [])])
            subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in known]
            for name in subs:
                yield node.lineno, name
            if len(subs) < len(node.names):
                yield node.lineno, base


def _graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports (each target cut to the nearest known module)."""
    known = _modules()
    graph: dict[str, set[str]] = {m: set() for m in known}
    for module, path in known.items():
        for _, name in _imports(module, path, known):
            while name and name not in known:
                name = name.rpartition(".")[0]
            if name and name != module:
                graph[module].add(name)
    return graph


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected groups of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                group = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    group.append(member)
                    if member == node:
                        break
                if len(group) > 1:
                    groups.append(sorted(group))
    return groups


def test_core_source_never_imports_a_job() -> None:
    offenders = []
    for path in (ROOT / "s3dsg").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            offenders += [f"{path.name}: {n}" for n in names if n.split(".")[0] in JOBS]
    assert offenders == []


def test_importing_core_loads_no_job_or_heavy_module() -> None:
    code = (
        "import sys, s3dsg; s3dsg.canonicalize('sitting on');"
        "bad = {'synth', 'annotate', 'pipeline', 'pyrender', 'torch', 'viser', 'open3d', 'pxr', 'cv2'};"
        "print(sorted(bad & set(sys.modules)))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.stdout.strip() == "[]", done.stderr


def test_user_layout_exists() -> None:
    for name in (
        "pyproject.toml",
        "synth",
        "annotate",
        "pipeline",
        "assets_manifest",
        "tests",
        "docs",
        "s3dsg",
    ):
        assert (ROOT / name).exists(), name


def test_no_job_imports_another() -> None:
    """Shared formats live in the core; a job reaching into another (even lazily) is a break."""
    known = _modules()
    offenders = []
    for module, path in known.items():
        job = module.split(".")[0]
        if job not in JOBS:
            continue
        for line, name in _imports(module, path, known):
            top = name.split(".")[0]
            if top in JOBS and top != job:
                offenders.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    assert offenders == []


def test_no_import_circles() -> None:
    assert _circles(_graph()) == []


def test_the_circle_finder_finds_circles() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": {"e"}}
    assert _circles(graph) == [["a", "b", "c"]]
    assert _circles({"a": {"b"}, "b": set()}) == []
