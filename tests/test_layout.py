"""The package's layout: subpackages by role, imports that only point down, no circles,
and the same seeded completion as before the modules moved."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import o3d_cpun
from o3d_cpun.core.evaluation import shapes

PACKAGE = Path(o3d_cpun.__file__).parent
BASE = {"errors", "config", "presets", "optional", "atomic", "_version"}

#: The layers, bottom up: a module may import its own layer and the ones below, and
#: inside a layer only what the order within it allows (geometry < models < the stages).
LAYERS = [
    ("base", lambda m: m.count(".") == 1 and m.split(".")[1] in BASE),
    ("core.geometry", lambda m: m.startswith("o3d_cpun.core.geometry")),
    ("core.models", lambda m: m.startswith("o3d_cpun.core.models")),
    ("core", lambda m: m.startswith("o3d_cpun.core") and not m.startswith(
        "o3d_cpun.core.evaluation")),
    ("core.evaluation", lambda m: m.startswith("o3d_cpun.core.evaluation")),
    ("io", lambda m: m.startswith("o3d_cpun.io")),
    ("adapter", lambda m: m.startswith("o3d_cpun.adapter")),
    ("mesh", lambda m: m.startswith("o3d_cpun.mesh")),
    ("review", lambda m: m.startswith("o3d_cpun.review")),
    ("batch", lambda m: m.startswith("o3d_cpun.batch")),
    ("cli", lambda m: m.startswith("o3d_cpun.cli")),
    ("api", lambda m: m in ("o3d_cpun", "o3d_cpun.__main__")),
]
#: Layers that stand side by side: neither may import the other.
SIDE_BY_SIDE = {frozenset({"core", "io"}), frozenset({"core.evaluation", "io"}),
                frozenset({"mesh", "review"})}


def _modules() -> dict[str, Path]:
    out = {}
    for p in sorted(PACKAGE.rglob("*.py")):
        parts = ("o3d_cpun",) + p.relative_to(PACKAGE).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = p
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """Every module of ours that ``name`` imports, anywhere in it (inside functions and
    TYPE_CHECKING blocks too)."""
    pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                full = f"{target}.{alias.name}"
                found.add(full if full in MODULES else target)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    return {m for m in found if m in MODULES and m != name}


GRAPH = {m: _imports(m, p) for m, p in MODULES.items()}


def _layer(name: str) -> int:
    return next(i for i, (_, match) in enumerate(LAYERS) if match(name))


def test_every_module_belongs_to_a_layer():
    for m in MODULES:
        assert _layer(m) >= 0, m


def test_imports_only_point_down():
    up = []
    for m, deps in GRAPH.items():
        for d in deps:
            a, b = LAYERS[_layer(m)][0], LAYERS[_layer(d)][0]
            if _layer(d) > _layer(m) or frozenset({a, b}) in SIDE_BY_SIDE:
                up.append(f"{m} ({a}) imports {d} ({b})")
    assert not up, "\n".join(up)


def test_no_two_modules_import_each_other_even_through_others():
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(GRAPH[m]):
            if state.get(d) == 1:
                cycle = stack[stack.index(d):] + [d]
                pytest.fail("import circle: " + " -> ".join(cycle))
            if d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)


def test_the_top_level_keeps_at_most_ten_modules():
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(top) <= 10, top


def test_every_subpackage_says_what_it_holds_and_may_import():
    for init in PACKAGE.rglob("__init__.py"):
        doc = ast.get_docstring(ast.parse(init.read_text()))
        assert doc and len(doc) > 80, f"{init} has no docstring worth the name"
        if init.parent != PACKAGE:
            assert "import" in doc, f"{init}: the docstring does not say what it may import"


def test_the_core_never_imports_open3d_or_pymeshlab():
    for m, p in MODULES.items():
        if not m.startswith("o3d_cpun.core"):
            continue
        for node in ast.walk(ast.parse(p.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for n in names:
                assert n.split(".")[0] not in ("open3d", "pymeshlab"), f"{m} imports {n}"


def test_a_seeded_completion_is_the_one_computed_before_the_modules_moved():
    # tests/data/seeded_ellipsoid.npz: the points written by the layout before the move
    # (float64, so another CPU's last bits do not grow into other points), the confidences
    # of the rim-band estimate
    ref = np.load(Path(__file__).parent / "data" / "seeded_ellipsoid.npz")
    p, _ = shapes.ellipsoid(1500, seed=4)
    obs = p[~shapes.cut_box(p, [0.15, -1, -1], [1, 1, 1])]
    np.testing.assert_array_equal(obs, ref["observed"])
    # the paper's preset is the configuration the file was written with
    res = o3d_cpun.complete_points(obs, preset="paper", epochs=80, restarts=2,
                                   precision="float64", seed=7, max_fit_points=400)
    np.testing.assert_array_equal(res.completed_mask, ref["completed"])
    np.testing.assert_array_equal(res.points[:obs.shape[0]], obs)
    diag = float(np.linalg.norm(obs.max(0) - obs.min(0)))
    # bit-identical on the machine that moved the modules; another CPU's BLAS may sum in
    # another order, so the bound leaves room for rounding and nothing else
    np.testing.assert_allclose(res.points, ref["points"], rtol=0, atol=1e-7 * diag)
    np.testing.assert_allclose(res.confidence, ref["confidence"], rtol=0, atol=1e-7)


def test_the_package_and_the_command_line_parser_load_without_the_models():
    # `o3d-cpun --help` and `import o3d_cpun` stay quick: the names above the base load on
    # first use (the models, and torch with them, only when a completion runs)
    import subprocess
    import sys
    code = ("import sys, o3d_cpun, o3d_cpun.cli; o3d_cpun.cli.build_parser(show_all=True); "
            "heavy = [m for m in ('torch', 'open3d', 'o3d_cpun.core.complete', "
            "'o3d_cpun.core.models') if m in sys.modules]; print(heavy); "
            "assert not heavy; assert callable(o3d_cpun.complete); "
            "assert 'o3d_cpun.core.complete' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
