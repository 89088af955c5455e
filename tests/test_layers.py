"""The import graph keeps the layers: tuners < fohflc_gym < agents < fohflc, and no cycles.

Every ``.py`` file of the four packages is parsed with :mod:`ast`; every import in it, at module
level or inside a function or class (``import x.y``, ``from x import y``, ``from . import y``,
``from ..x import y``), becomes an edge to the project module it names. ``from pkg import name``
points at the submodule ``pkg.name`` when there is one, else at ``pkg`` (its ``__init__``). The
implicit import of a parent package (``import a.b`` runs ``a/__init__.py``) is not an edge:
every submodule would otherwise form a cycle with an ``__init__`` that imports it.

Imports made at run time through :mod:`importlib` are edges too, where the module's name can be
read from the code: ``importlib.import_module("a.b")`` (also ``import_module`` imported from
``importlib``, and ``__import__("a.b")``); a relative name with a literal ``package=``
(``import_module(".b", "a")``, or ``package=__package__`` / ``__name__`` for the file's own
package); an f-string, by its literal prefix (``import_module(f"a.b.{name}")`` is an edge to every
project module under ``a.b``); and a subscript or name of a module-level dict, tuple, list or set
of literal strings (``import_module(_EXPORTS[name])``, the lazy exports of ``fohflc_gym`` and
``agents.rl``: an edge to every module its values name). A name computed any other way (read
from a file, an entry point, an argument) is not followed: the tuner registry's plugins and
``--tuner-module`` files are the user's, not the project's.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: Bottom to top; a module may import only from its own layer or a lower one.
LAYERS = ("tuners", "fohflc_gym", "agents", "fohflc")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    """Project module name -> file, for every ``.py`` file of the four packages."""
    out = {}
    for top in LAYERS:
        for path in sorted((ROOT / top).rglob("*.py")):
            out[_module_name(path)] = path
    return out


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The project module that ``name`` (dotted) lives in, or None outside the project."""
    while name:
        if name in modules:
            return name
        name = name.rpartition(".")[0]
    return None


def _literal_strings(node: ast.AST) -> list[str] | None:
    """The strings of a literal str, or of a dict (its values), tuple, list or set of them."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return [node.value]
    items = node.values if isinstance(node, ast.Dict) else (
        node.elts if isinstance(node, (ast.Tuple, ast.List, ast.Set)) else None)
    if items is None or not all(isinstance(v, ast.Constant) and isinstance(v.value, str)
                                for v in items):
        return None
    return [v.value for v in items]


def _module_constants(tree: ast.Module) -> dict[str, list[str]]:
    """Module-level names bound to literal strings or containers of them (``_EXPORTS = {...}``)."""
    out: dict[str, list[str]] = {}
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else (
            [node.target] if isinstance(node, ast.AnnAssign) and node.value else [])
        for t in targets:
            if isinstance(t, ast.Name) and (values := _literal_strings(node.value)) is not None:
                out[t.id] = values
    return out


def _is_import_call(node: ast.Call) -> bool:
    """``importlib.import_module(...)``, ``import_module(...)`` or ``__import__(...)``."""
    f = node.func
    if isinstance(f, ast.Attribute):
        return f.attr == "import_module" and isinstance(f.value, ast.Name) and \
            f.value.id == "importlib"
    return isinstance(f, ast.Name) and f.id in ("import_module", "__import__")


def _dynamic_names(node: ast.Call, constants: dict[str, list[str]], package: str,
                   modules: dict[str, Path]) -> list[str]:
    """The dotted names an import call can load, as far as the code says (module docstring)."""
    if not node.args:
        return []
    arg = node.args[0]
    if isinstance(arg, ast.JoinedStr):  # f"a.b.{x}": every module under the literal prefix
        head = arg.values[0] if arg.values else None
        prefix = head.value if isinstance(head, ast.Constant) else ""
        if not prefix or prefix.startswith("."):
            return []
        return [m for m in modules if m.startswith(prefix)] or [prefix.rstrip(".")]
    if isinstance(arg, ast.Subscript):
        arg = arg.value
    if isinstance(arg, ast.Name):
        names = constants.get(arg.id, [])
    else:
        names = _literal_strings(arg) or []
    if not any(n.startswith(".") for n in names):
        return names
    pkg_node = node.args[1] if len(node.args) > 1 else next(
        (k.value for k in node.keywords if k.arg == "package"), None)
    if isinstance(pkg_node, ast.Constant) and isinstance(pkg_node.value, str):
        anchor = pkg_node.value
    elif isinstance(pkg_node, ast.Name) and pkg_node.id in ("__package__", "__name__"):
        anchor = package
    else:
        return [n for n in names if not n.startswith(".")]
    out = []
    for n in names:
        if n.startswith("."):
            level = len(n) - len(n.lstrip("."))
            base = anchor.split(".")
            base = base[:len(base) - (level - 1)]
            n = ".".join(base + ([n.lstrip(".")] if n.lstrip(".") else []))
        out.append(n)
    return out


def _imports(mod: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The project modules that ``mod`` imports, anywhere in its file."""
    is_pkg = path.name == "__init__.py"
    package = mod if is_pkg else mod.rpartition(".")[0]
    found: set[str] = set()
    tree = ast.parse(path.read_text(), filename=str(path))
    constants = _module_constants(tree)
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and _is_import_call(node):
            for name in _dynamic_names(node, constants, package, modules):
                if (target := _resolve(name, modules)) is not None:
                    found.add(target)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if (target := _resolve(alias.name, modules)) is not None:
                    found.add(target)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                if not base or node.level - 1 > len(package.split(".")):
                    raise AssertionError(f"{path}: relative import beyond the top package")
                base_name = ".".join(base + ([node.module] if node.module else []))
            else:
                base_name = node.module or ""
            for alias in node.names:
                sub = f"{base_name}.{alias.name}"
                if sub in modules:  # from pkg import submodule
                    found.add(sub)
                elif (target := _resolve(base_name, modules)) is not None:
                    found.add(target)
    found.discard(mod)
    return found


def import_graph() -> dict[str, set[str]]:
    """module -> the project modules it imports."""
    modules = _modules()
    return {m: _imports(m, p, modules) for m, p in modules.items()}


def _layer(mod: str) -> int:
    return LAYERS.index(mod.split(".")[0])


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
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
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def _edges_text(edges) -> str:
    return "\n".join(f"  {a} -> {b}" for a, b in sorted(edges))


def test_the_graph_sees_every_kind_of_import():
    g = import_graph()
    assert "fohflc.cli" in g and "tuners" in g and "agents.rl" in g
    assert "fohflc.simulate" in g["fohflc.cli"]              # from fohflc import simulate
    assert "tuners.cuckoo" in g["fohflc.reproduce"]          # from tuners.cuckoo import ...
    assert "fohflc_gym.objective" in g["fohflc.tune"]        # inside a function
    assert "agents.rl.train" in g["agents.rl"]               # import_module(_EXPORTS[name])
    assert "fohflc_gym.evaluate" in g["fohflc_gym"]          # the same, the core's exports


def test_the_graph_reads_the_names_given_to_importlib(tmp_path):
    pkg = tmp_path / "p"
    pkg.mkdir()
    for name in ("__init__", "a", "b", "c"):
        (pkg / f"{name}.py").write_text("")
    (pkg / "sub").mkdir()
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "d.py").write_text("")
    (pkg / "main.py").write_text(
        "import importlib\n"
        "from importlib import import_module\n"
        "_LAZY = {'x': 'p.b', 'y': 'p.c'}\n"
        "def f(name, k):\n"
        "    importlib.import_module('p.a')\n"
        "    import_module(f'p.sub.{name}')\n"
        "    import_module(_LAZY[k])\n"
        "    importlib.import_module(name)\n"           # not readable: no edge
        "    importlib.import_module('.a', __package__)\n")
    modules = {"p": pkg / "__init__.py", "p.a": pkg / "a.py", "p.b": pkg / "b.py",
               "p.c": pkg / "c.py", "p.sub": pkg / "sub" / "__init__.py",
               "p.sub.d": pkg / "sub" / "d.py", "p.main": pkg / "main.py"}
    assert _imports("p.main", modules["p.main"], modules) == {"p.a", "p.b", "p.c", "p.sub.d"}


def test_no_module_imports_from_a_higher_layer():
    g = import_graph()
    up = {(a, b) for a, targets in g.items() for b in targets if _layer(b) > _layer(a)}
    assert not up, "imports from a higher layer (" + " < ".join(LAYERS) + "):\n" + \
        _edges_text(up)


def test_tuners_import_nothing_of_the_project():
    g = import_graph()
    out = {(a, b) for a, targets in g.items() if _layer(a) == 0 for b in targets
           if _layer(b) != 0}
    assert not out, "tuners imports the project:\n" + _edges_text(out)


def test_no_import_cycles():
    g = import_graph()
    cycles = _cycles(g)
    lines = []
    for comp in cycles:
        members = set(comp)
        lines.append(", ".join(comp) + ":\n" + _edges_text(
            (a, b) for a in comp for b in g[a] if b in members))
    assert not cycles, "import cycles (strongly connected components):\n" + "\n".join(lines)


def test_cycle_finder_finds_a_package_importing_its_submodule_and_back():
    g = {"p": {"p.a"}, "p.a": {"p"}, "p.b": {"p.a"}, "q": set()}
    assert _cycles(g) == [["p", "p.a"]]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
