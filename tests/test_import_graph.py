"""The package's import graph, read statically (``ast``, nothing is imported): no circles, no upward imports.

Layers, lowest first (a module may import its own layer and the layers below it)::

    0  errors, prompts, video_backend,  leaf modules: import nothing of the package
       threads
    1  geometry                         SE(3) math (numpy / torch)
    2  control                          gains, admittance
    3  datasets.schema                  feature names, dimensions, rates, camera names (pure names)
    4  processors                       world <-> EE math (frames) and the LeRobot steps on it
    5  datasets, reference              conversion / recording / Hub; reference-frame providers
                                        (reference.platform: the peg and board dimensions)
    6  envs                             the MuJoCo env (builds scenes from reference.platform,
                                        uses reference providers)
    7  teleop                           teleoperators
    8  robots                           the simulated robot (drives envs, reads teleop's keys)
    9  policies                         G-CompACT
    10 benchmark
    11 cli
    12 the package root, _registry     registration of everything (by module name strings)

A module belongs to the layer of the longest listed prefix of its dotted name (``datasets.schema``
is layer 3, ``datasets.convert`` layer 5).

Checked:

1. no circles, over *all* imports of the package's modules (function-level too: a lazy import
   still ties two modules together, so neither can be read, tested or moved alone);
2. no upward import at module level (an upward import inside a function, e.g. ``datasets.collect``
   running the env, is allowed: it is a driver calling down into a higher layer on demand);
3. no module imports another package's private module (``geometry._backend``): packages export
   what others need.

``if TYPE_CHECKING:`` blocks are not imports at run time and are skipped. Importing ``a.b.c``
runs ``a/__init__`` and ``a/b/__init__`` too, so for circles those count as imported (except the
importer's own enclosing packages, which are already being imported); checks 2 and 3 look at the
module named (a package's ``__init__`` is checked as an importer of its own).
"""

from __future__ import annotations

import ast
from pathlib import Path

PKG = "lerobot_equicontact"
ROOT = Path(__file__).resolve().parents[1] / PKG

LAYERS: list[tuple[str, ...]] = [
    ("errors", "prompts", "video_backend", "threads"),
    ("geometry",),
    ("control",),
    ("datasets.schema",),
    ("processors",),
    ("datasets", "reference"),
    ("envs",),
    ("teleop",),
    ("robots",),
    ("policies",),
    ("benchmark",),
    ("cli",),
    ("", "_registry"),  # "" = the package root
]

#: (importer, imported) -> why it may stay. Keep it short; every entry is a debt.
ALLOWED_UPWARD: dict[tuple[str, str], str] = {}
#: frozenset of the modules of a circle -> why it may stay.
ALLOWED_CYCLES: dict[frozenset[str], str] = {}
#: (importer, private module) -> why it may stay.
ALLOWED_PRIVATE: dict[tuple[str, str], str] = {}

#: Names with one definition (a literal value) in the package: in schema, or where schema takes them from.
#: Other modules may alias them (``CONTROL_FPS = v.CONTROL_FPS``, ``GCEV_NAMES = list(schema.GCEV_NAMES)``).
DEFINED_ONCE: dict[str, tuple[str, ...]] = {
    f"{PKG}.datasets.schema": ("FPS", "CONTROL_FPS", "WRIST_CAMERAS", "EXTERNAL_CAMERAS", "POSE_NAMES", "WRENCH_NAMES",
                               "GAIN_NAMES", "GCEV_NAMES", "EE_ACTION_NAMES", "POSE9_NAMES", "WORLD_POSE_DIM"),
    f"{PKG}.geometry.layouts": ("POS_ROT6D_DIM",),
    f"{PKG}.reference.platform": ("PEG_SIDE", "PEG_LENGTH", "BOARD_HALF", "BOARD_THICKNESS", "HOLE_DEPTH",
                                  "TAPE_INNER_HALF", "TAPE_WIDTH"),
    f"{PKG}.reference.checkpoints": ("_HUB_ID",),
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES: dict[str, Path] = {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(body: list[ast.stmt], module_level_only: bool, in_function: bool = False):
    """``(import node, inside a function?)`` for the import statements of ``body``, recursively."""
    for node in body:
        if isinstance(node, ast.Import | ast.ImportFrom):
            yield node, in_function
            continue
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            yield from _imports(node.orelse, module_level_only, in_function)
            continue
        is_function = isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
        if is_function and module_level_only:
            continue
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.stmt):
                yield from _imports([child], module_level_only, in_function or is_function)
            elif isinstance(child, ast.excepthandler | ast.match_case):
                yield from _imports(child.body, module_level_only, in_function or is_function)


def _targets(module: str, node: ast.Import | ast.ImportFrom) -> set[str]:
    """The package's modules an import statement names (resolved to modules that exist)."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        if node.level:
            base = module.split(".") if MODULES[module].name == "__init__.py" else module.split(".")[:-1]
            base = base[: len(base) - (node.level - 1)]
            source = ".".join(base + ([node.module] if node.module else []))
        else:
            source = node.module or ""
        # `from pkg import sub` imports the submodule pkg.sub; `from mod import name` imports mod
        names = [f"{source}.{a.name}" if f"{source}.{a.name}" in MODULES else source for a in node.names]
    out = set()
    for name in names:
        if name != PKG and not name.startswith(PKG + "."):
            continue
        while name not in MODULES:
            name = name.rsplit(".", 1)[0]
        out.add(name)
    return out


def _with_packages(module: str, targets: set[str]) -> set[str]:
    """``targets`` plus their enclosing packages that ``module`` is not inside."""
    out = set()
    for t in targets:
        parts = t.split(".")
        for i in range(1, len(parts) + 1):
            pkg = ".".join(parts[:i])
            if not (module == pkg or module.startswith(pkg + ".")):
                out.add(pkg)
    out.discard(module)
    return out


def import_graph(module_level_only: bool, with_packages: bool = True) -> dict[str, set[str]]:
    """``{module: the modules it imports}``; ``with_packages``: plus the packages those run."""
    graph = {}
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        targets = set()
        for node, _ in _imports(tree.body, module_level_only):
            targets |= _targets(module, node)
        targets.discard(module)
        graph[module] = _with_packages(module, targets) if with_packages else targets
    return graph


def layer(module: str) -> int:
    rel = "" if module == PKG else module[len(PKG) + 1:]
    best: tuple[int, int] | None = None
    for i, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            if rel == prefix or (prefix and rel.startswith(prefix + ".")):
                if best is None or len(prefix) > best[1]:
                    best = (i, len(prefix))
    assert best is not None, f"{module}: in no layer; add it to LAYERS in {__file__}"
    return best[0]


def strongly_connected_components(graph: dict[str, set[str]]) -> list[set[str]]:
    """Tarjan's algorithm (iterative); components with more than one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = len(index)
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
                        out.append(comp)
    return out


def _short(module: str) -> str:
    return module[len(PKG) + 1:] or PKG


def test_every_module_has_a_layer():
    for module in MODULES:
        layer(module)


def test_no_import_circles():
    graph = import_graph(module_level_only=False)
    circles = [c for c in strongly_connected_components(graph) if frozenset(c) not in ALLOWED_CYCLES]
    report = []
    for comp in circles:
        edges = sorted(f"{_short(a)} -> {_short(b)}" for a in comp for b in graph[a] if b in comp)
        report.append("; ".join(edges))
    assert not circles, "import circles (function-level imports included):\n  " + "\n  ".join(report)


def test_no_upward_imports_at_module_level():
    # the modules named: `from ..datasets import schema` runs datasets/__init__ (layer 5) too, but
    # a package's __init__ is checked as an importer itself
    graph = import_graph(module_level_only=True, with_packages=False)
    upward = sorted(
        f"{_short(a)} (layer {layer(a)}) -> {_short(b)} (layer {layer(b)})"
        for a, targets in graph.items() for b in targets
        if layer(b) > layer(a) and (a, b) not in ALLOWED_UPWARD
    )
    assert not upward, "module-level imports of a higher layer (see this file's docstring):\n  " + "\n  ".join(upward)


def test_no_private_module_of_another_package():
    graph = import_graph(module_level_only=False, with_packages=False)
    bad = []
    for a, targets in graph.items():
        for b in targets:
            package, _, leaf = b.rpartition(".")
            if leaf.startswith("_") and not (a == package or a.startswith(package + ".")) \
                    and (a, b) not in ALLOWED_PRIVATE:
                bad.append(f"{_short(a)} -> {_short(b)}")
    assert not bad, "private modules imported from outside their package:\n  " + "\n  ".join(sorted(bad))


def test_allow_lists_are_current():
    """An allow-list entry that no longer matches anything must go."""
    full = import_graph(module_level_only=False, with_packages=False)
    top = import_graph(module_level_only=True, with_packages=False)
    cycles = {frozenset(c) for c in strongly_connected_components(import_graph(module_level_only=False))}
    assert set(ALLOWED_CYCLES) <= cycles, set(ALLOWED_CYCLES) - cycles
    assert all(b in top[a] for a, b in ALLOWED_UPWARD), ALLOWED_UPWARD
    assert all(b in full[a] for a, b in ALLOWED_PRIVATE), ALLOWED_PRIVATE


def test_checker_sees_function_level_relative_and_type_checking_imports():
    """The reader itself: relative forms resolve, function-level imports count for circles only,
    ``if TYPE_CHECKING:`` blocks are skipped."""
    src = ast.parse(
        "from typing import TYPE_CHECKING\n"
        "from . import schema\n"
        "from ..geometry import lie\n"
        "if TYPE_CHECKING:\n"
        "    from ..envs import pih_env\n"
        "def f():\n"
        "    from .hub import push_dataset\n"
    )
    module = f"{PKG}.datasets.convert"
    top = set().union(*(_targets(module, n) for n, _ in _imports(src.body, True)))
    full = set().union(*(_targets(module, n) for n, _ in _imports(src.body, False)))
    assert top == {f"{PKG}.datasets.schema", f"{PKG}.geometry.lie"}
    assert full == top | {f"{PKG}.datasets.hub"}
    assert _with_packages(module, {f"{PKG}.geometry.lie"}) == {f"{PKG}.geometry", f"{PKG}.geometry.lie"}
    assert strongly_connected_components({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [{"a", "b", "c"}]


def _literal_assignments(path: Path) -> set[str]:
    """Module-level names assigned a literal (``X = 30``, ``X = ("a", "b")``, ``X = re.compile(...)``)."""
    out = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Assign | ast.AnnAssign) and node.value is not None:
            value = node.value
            if not (isinstance(value, ast.Call) and ast.unparse(value.func) == "re.compile"):
                try:
                    ast.literal_eval(value)
                except ValueError:
                    continue
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            out |= {t.id for t in targets if isinstance(t, ast.Name)}
    return out


def test_names_and_dimensions_are_defined_once():
    """The schema's names, the rate, the cameras and the board are written once; the rest alias them."""
    owner = {name: module for module, names in DEFINED_ONCE.items() for name in names}
    found = {name: [] for name in owner}
    for module, path in MODULES.items():
        for name in _literal_assignments(path) & set(owner):
            found[name].append(module)
    wrong = {name: [_short(m) for m in mods] for name, mods in found.items() if set(mods) - {owner[name]}}
    assert not wrong, f"defined (as a literal) outside their one place {DEFINED_ONCE}: {wrong}"


def test_the_old_import_locations_alias_the_one_definition():
    from lerobot_equicontact import geometry
    from lerobot_equicontact.datasets import convert, schema
    from lerobot_equicontact.envs import core, pih_env, scene, validation
    from lerobot_equicontact.reference import checkpoints, platform
    from lerobot_equicontact.reference.template import PlatformGeometry

    assert convert.GCEV_NAMES == list(schema.GCEV_NAMES) == ["e_px", "e_py", "e_pz", "e_rx", "e_ry", "e_rz"]
    assert convert.EE_ACTION_NAMES == list(schema.EE_ACTION_NAMES) and len(schema.EE_ACTION_NAMES) == schema.EE_ACTION_DIM
    assert convert.WRENCH_NAMES == list(schema.WRENCH_NAMES)
    assert schema.EE_STATE_NAMES == schema.GCEV_NAMES + schema.WRENCH_NAMES and len(schema.EE_STATE_NAMES) == 12
    assert scene.WRIST_CAMERAS is schema.WRIST_CAMERAS and scene.EXTERNAL_CAMERAS is schema.EXTERNAL_CAMERAS
    assert pih_env.CONTROL_FPS == core.CONTROL_FPS == validation.CONTROL_FPS == schema.FPS == 30
    assert pih_env.PegInHoleEnv is core.EquiContactEnv  # the old name
    assert schema.WORLD_POSE_DIM == geometry.POS_ROT6D_DIM == 9
    assert scene.HOLE_DEPTH == platform.HOLE_DEPTH and PlatformGeometry().board_size == 2 * scene.BOARD_HALF
    assert validation.checkpoint_source is checkpoints.checkpoint_source
    assert validation.CheckpointNotFoundError is checkpoints.CheckpointNotFoundError
