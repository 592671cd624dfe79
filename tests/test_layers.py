"""The package's layers, read from the source: every import statement of every module (function-level
imports included) is resolved to the module it names, and the rules of docs/layout.md "Layout" are checked.

* Each module imports only from strictly lower layers or from its own subpackage (the base
  modules count as one); two packages of one layer do not import each other; the facade
  (``wmr_casadi/__init__.py``, ``__main__.py``) sits on top and may import anything, and nothing
  else imports it.
* No import circles anywhere in the module graph (relative imports resolved, ``from . import x``
  resolved to the module ``x``).
* No module imports a name starting with ``_`` from another module of the package.
* Below the apps layer nothing prints, exits or reads the keyboard; below the scenario layer
  nothing imports ``tomllib`` (only scenarios and apps read scenario files).
* Tests import only ``wmr_casadi``, third-party packages and ``helpers`` (no test module imports
  another).
* No module is longer than MAX_LINES (about 600 lines: a room a reader takes in at one sitting; a
  module that grows past it holds more than one idea and is split along its seams), and none in
  ``planning/`` longer than MAX_PLANNING_LINES.
* docs/layout.md "Layout" names every module file of the package, and only existing ones.

Each check collects every violation with its ``file:line`` and reports them all at once.
:func:`check_package` is also run on a small fake package with known faults, so that the checks
are seen to fail.
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "wmr_casadi"
TESTS = ROOT / "tests"

# bottom to top; a name is a base module (errors.py) or a subpackage (grids/)
LAYERS = {
    "errors": 0, "progress": 0, "layout": 0, "fields": 0, "resources": 0, "interrupts": 0, "status": 0,
    "grids": 1, "viz": 1,
    "geometry": 2, "results": 2,
    "models": 3,
    "simulation": 4,
    "planning": 5,
    "scenarios": 6,
    "apps": 7,
}
TOP = {"", "__main__"}              # the facade: wmr_casadi/__init__.py and wmr_casadi/__main__.py
APPS = LAYERS["apps"]               # the only layer (with the facade) that prints or exits
SCENARIOS = LAYERS["scenarios"]     # the lowest layer that may read scenario (TOML) files
FORBIDDEN_CALLS = {"print", "exit", "quit", "input", "sys.exit", "os._exit",
                   "sys.stdout.write", "sys.stderr.write"}
TOML_READERS = {"tomllib", "tomli"}
# the size of a room: "about 600 lines" allows a few lines over, never a second idea
MAX_LINES = 620
MAX_PLANNING_LINES = 520


# --------------------------------------------------------------------------------------------
# the module graph
# --------------------------------------------------------------------------------------------

def module_files(root: Path, package: str) -> dict[str, Path]:
    """Dotted module name -> file, for every .py file of the package below ``root``."""
    out = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = path.relative_to(root).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _is_package(path: Path) -> bool:
    return path.name == "__init__.py"


def imports_of(path: Path, name: str, modules: dict[str, Path]):
    """``(line, target module, imported names)`` for every import statement of the module, with the
    target inside the package resolved (``from . import x`` names the module ``x`` if it is one);
    targets outside the package are returned as written (their top-level name)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = name if _is_package(path) else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name, []
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module
            names = [a.name for a in node.names]
            submodules = [n for n in names if f"{source}.{n}" in modules]
            for n in submodules:                    # from . import x: the module x
                yield node.lineno, f"{source}.{n}", [n]
            rest = [n for n in names if n not in submodules]
            if rest or not names:
                yield node.lineno, source, rest


def calls_of(path: Path):
    """``(line, dotted name)`` of every call to a plain name or dotted attribute chain."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            parts, f = [], node.func
            while isinstance(f, ast.Attribute):
                parts.append(f.attr)
                f = f.value
            if isinstance(f, ast.Name):
                yield node.lineno, ".".join([f.id, *reversed(parts)])
        elif isinstance(node, ast.Raise) and node.exc is not None:
            exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            if isinstance(exc, ast.Name) and exc.id == "SystemExit":
                yield node.lineno, "raise SystemExit"


def _layer_key(module: str, package: str) -> str:
    """The layer name of a module: '' for the facade, else the first name below the package."""
    rest = module[len(package) + 1:] if module != package else ""
    return rest.split(".")[0]


def _unit(module: str, package: str, layers: dict[str, int]) -> str:
    """The subpackage a module belongs to; the base modules (layer 0) are one unit, so that
    ``progress`` may raise the ``errors`` of the base (circles among them are still refused)."""
    key = _layer_key(module, package)
    return f"{package}.<base>" if layers.get(key) == 0 else f"{package}.{key}"


def _cycles(edges: dict[str, dict[str, tuple[Path, int]]]) -> list[list[str]]:
    """One cycle (as a closed node list) per strongly connected component with a cycle (Tarjan)."""
    index, low, stack, on, sccs = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, {}):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            sccs.append(comp)

    for v in sorted(edges):
        if v not in index:
            visit(v)
    out = []
    for comp in sccs:
        members = set(comp)
        start = min(comp)
        if len(comp) == 1 and start not in edges.get(start, {}):
            continue
        # breadth-first from start back to start, inside the component
        prev, frontier, found = {}, [start], None
        while frontier and found is None:
            nxt = []
            for v in frontier:
                for w in sorted(edges.get(v, {})):
                    if w == start:
                        found = v
                        break
                    if w in members and w not in prev:
                        prev[w] = v
                        nxt.append(w)
                if found is not None:
                    break
            frontier = nxt
        path = [start]
        v = found
        while v != start:
            path.append(v)
            v = prev[v]
        out.append([start, *reversed(path[1:]), start])
    return out


def check_package(root: Path, package: str = PACKAGE, layers: dict[str, int] = LAYERS) -> list[str]:
    """Every violation of the layer rules in the package below ``root``, as ``file:line: message``."""
    modules = module_files(root, package)
    problems: list[str] = []
    edges: dict[str, dict[str, tuple[Path, int]]] = {m: {} for m in modules}

    def where(path, line):
        return f"{path.relative_to(root)}:{line}"

    def rank(module):
        key = _layer_key(module, package)
        return len(layers) + 1 if key in TOP else layers.get(key)

    for name, path in modules.items():
        my_rank = rank(name)
        if my_rank is None:
            problems.append(f"{where(path, 1)}: {name} is in no layer (add it to LAYERS and docs/layout.md)")
            continue
        for line, target, names in imports_of(path, name, modules):
            top = target.split(".")[0]
            if top in TOML_READERS and my_rank < layers["scenarios"]:
                problems.append(f"{where(path, line)}: {name} imports {target}: only the scenario layer "
                                "and above read scenario files")
            if top != package:
                continue
            if target not in modules:
                problems.append(f"{where(path, line)}: {name} imports {target}, which is not a module")
                continue
            edges[name].setdefault(target, (path, line))
            private = [n for n in names if n.startswith("_") and not n.startswith("__")]
            if private and target != name:
                problems.append(f"{where(path, line)}: {name} imports the private name(s) "
                                f"{', '.join(private)} from {target}")
            if _unit(name, package, layers) == _unit(target, package, layers) or my_rank > len(layers):
                continue                            # its own subpackage, or the facade
            their_rank = rank(target)
            if their_rank is None:
                continue                            # reported for the target itself
            if their_rank >= my_rank:
                how = "the same layer" if their_rank == my_rank else "a higher layer"
                problems.append(f"{where(path, line)}: {name} imports {target}, from {how} "
                                f"({_layer_key(target, package) or 'the facade'})")
        n_lines = len(path.read_text().splitlines())
        limit = MAX_PLANNING_LINES if _layer_key(name, package) == "planning" else MAX_LINES
        if n_lines > limit:
            problems.append(f"{where(path, n_lines)}: {name} has {n_lines} lines, more than {limit}: "
                            "split it along its seams")
        if my_rank < layers["apps"]:
            for line, call in calls_of(path):
                if call in FORBIDDEN_CALLS or call == "raise SystemExit":
                    problems.append(f"{where(path, line)}: {name} calls {call}: only the apps print or exit")

    for cycle in _cycles(edges):
        steps = [f"{a} -> {b} ({where(*edges[a][b])})" for a, b in zip(cycle, cycle[1:])]
        problems.append(f"{where(modules[cycle[0]], 1)}: import circle: " + "; ".join(steps))
    return problems


# --------------------------------------------------------------------------------------------
# the tests
# --------------------------------------------------------------------------------------------

def test_layers_of_the_package():
    problems = check_package(ROOT)
    assert not problems, "layer violations:\n" + "\n".join(problems)


def test_every_package_module_is_in_a_layer():
    names = {_layer_key(m, PACKAGE) for m in module_files(ROOT, PACKAGE)}
    assert names - set(LAYERS) - TOP == set()


FAKE = {
    "errors.py": "class Oops(Exception):\n    pass\n",
    "__init__.py": "from .apps.main import run\n",
    "grids/__init__.py": "",
    "grids/files.py": ("from ..errors import Oops\n"
                       "def read():\n"
                       "    from ..models import vehicle\n"          # upward, inside a function
                       "    return vehicle\n"
                       "def _hidden():\n"
                       "    pass\n"),
    "viz/__init__.py": "from ..grids import files\n",                  # same layer
    "geometry/__init__.py": "",
    "geometry/terrain.py": "import tomllib\nfrom ..grids.files import _hidden\n",  # toml, private
    "models/__init__.py": "",
    "models/vehicle.py": "from . import signals\nprint('hello')\n",
    "models/signals.py": "from .vehicle import thing\nimport sys\ndef f():\n    sys.exit(2)\n",
    "apps/__init__.py": "",
    "apps/main.py": "import tomllib\nimport sys\ndef run():\n    print('ok')\n    sys.exit(0)\n",
    "apps/big.py": "x = 1\n" * (MAX_LINES + 1),
    "planning/__init__.py": "",
    "planning/solver.py": "y = 2\n" * (MAX_PLANNING_LINES + 1),
}


def test_the_checker_reports_each_kind_of_violation(tmp_path):
    for rel, text in FAKE.items():
        path = tmp_path / "fakepkg" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    problems = "\n".join(check_package(tmp_path, "fakepkg"))

    def reported(*patterns):
        return any(all(re.search(p, line) for p in patterns) for line in problems.splitlines())

    f = re.escape
    assert reported(f("fakepkg/grids/files.py:3:"), "imports fakepkg.models.vehicle", "higher layer"), problems
    assert reported(f("fakepkg/viz/__init__.py:1:"), "imports fakepkg.grids.files", "same layer"), problems
    assert reported(f("fakepkg/geometry/terrain.py:2:"), "private", "_hidden"), problems
    assert reported(f("fakepkg/geometry/terrain.py:1:"), "tomllib"), problems
    assert reported("import circle", f("fakepkg.models.signals -> fakepkg.models.vehicle"),
                    f("fakepkg.models.vehicle -> fakepkg.models.signals (fakepkg/models/vehicle.py:1)")), problems
    assert reported(f("fakepkg/models/vehicle.py:2:"), "calls print"), problems
    assert reported(f("fakepkg/models/signals.py:4:"), "calls sys.exit"), problems
    assert reported(f("fakepkg/apps/big.py:"), f"{MAX_LINES + 1} lines, more than {MAX_LINES}"), problems
    assert reported(f("fakepkg/planning/solver.py:"), f"more than {MAX_PLANNING_LINES}"), problems
    # the apps and the facade may print, exit, read TOML and import anything
    assert "apps/main.py" not in problems and "fakepkg/__init__.py" not in problems, problems
    assert len(problems.splitlines()) == 9, problems


def test_tests_import_no_other_test_module():
    own = {p.stem for p in TESTS.glob("*.py")} - {"helpers"}
    problems = []
    for path in sorted(TESTS.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.ImportFrom) and node.level:
                problems.append(f"{path.relative_to(ROOT)}:{node.lineno}: relative import")
                continue
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module]
            else:
                continue
            for n in names:
                if n.split(".")[0] in own:
                    problems.append(f"{path.relative_to(ROOT)}:{node.lineno}: imports the test module {n} "
                                    "(shared helpers belong in tests/helpers.py)")
    assert not problems, "\n".join(problems)


def layout_section() -> str:
    text = (ROOT / "docs" / "layout.md").read_text() + "\n## end\n"
    m = re.search(r"^## Layout\n(.*?)(?=^## )", text, flags=re.S | re.M)
    assert m, "docs/layout.md has no '## Layout' section"
    return m.group(1)


def test_readme_layout_names_every_module_and_only_existing_ones():
    section = layout_section()
    named = set(re.findall(rf"`({PACKAGE}/[\w/]*?(?:\.py|/))`", section))
    files = {p.relative_to(ROOT).as_posix() for p in (ROOT / PACKAGE).rglob("*.py")}
    covered = {n for n in named if n.endswith(".py")} | {f"{n}__init__.py" for n in named if n.endswith("/")}
    assert files - covered == set(), "modules missing from docs/layout.md 'Layout'"
    assert covered - files == set(), "docs/layout.md 'Layout' names modules that do not exist"
