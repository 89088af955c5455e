"""numpydoc's validation of the public docstrings, package by package.

ruff's pydocstyle rules (``D``, numpy convention; ``ruff check .``) check that docstrings are
there and well formed; this checks their sections against the signatures: every parameter
documented with a type, a Returns section where something is returned, and so on. The checks
and the exclusions are ``[tool.numpydoc_validation]`` in pyproject.toml. Done: ``tuners``,
``agents`` and the modules of ``fohflc_gym`` listed. Still to do: the rest of ``fohflc_gym``
(``control``, ``envs``, ``export``, ``backend``, ``deployment``, ``engine``, ``evaluate``,
``objective``, ``provenance``) and ``fohflc`` (add a package or module to ``CHECKED`` when it
passes, and to the pattern of ruff's per-file-ignores in pyproject.toml).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

# numpydoc is in the dev extra; imported plainly so that a missing checker fails, not skips
from numpydoc.hooks import validate_docstrings

ROOT = Path(__file__).resolve().parents[1]
CHECKED = ["tuners", "agents", "fohflc_gym/metrics.py", "fohflc_gym/stats.py",
           "fohflc_gym/validation.py", "fohflc_gym/plant.py", "fohflc_gym/payload.py",
           "fohflc_gym/disturbance.py", "fohflc_gym/trajectory.py", "fohflc_gym/scenarios.py",
           "fohflc_gym/episode.py", "fohflc_gym/paper_data.py", "fohflc_gym/fuzzy.py",
           "fohflc_gym/fractional.py", "fohflc_gym/__init__.py", "fohflc_gym/policy.py",
           "fohflc_gym/plots.py", "fohflc_gym/ioh_problems.py"]
# A property is documented as an attribute is (numpydoc's own guide): a summary, no Returns;
# its summary is a noun phrase ("Evaluations left in the budget."), not a verb.
PROPERTY_EXEMPT = {"RT01", "SS05"}


def _is_property(node: ast.AST) -> bool:
    return isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and any(
        (isinstance(d, ast.Name) and d.id in ("property", "cached_property"))
        or (isinstance(d, ast.Attribute) and d.attr in ("setter", "cached_property"))
        for d in node.decorator_list)


class _Visitor(validate_docstrings.DocstringVisitor):
    def _get_numpydoc_issues(self, node: ast.AST) -> None:
        # a function defined inside a function is not API (pydocstyle counts it private too)
        if not any(isinstance(a, ast.FunctionDef | ast.AsyncFunctionDef) for a in self.stack[:-1]):
            super()._get_numpydoc_issues(node)

    def _ignore_issue(self, node: ast.AST, check: str) -> bool:
        if check in PROPERTY_EXEMPT and _is_property(node):
            return True
        return super()._ignore_issue(node, check)


def findings(package: str, root: Path = ROOT) -> list[str]:
    config = validate_docstrings.parse_config(root)
    out = []
    top = root / package
    for path in [top] if top.is_file() else sorted(top.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        visitor = _Visitor(filepath=rel, config=config)
        visitor.visit(ast.parse(path.read_text(encoding="utf-8")))
        out += [f"{where} {name}: {check} {text}" for where, name, check, text in
                visitor.findings]
    return out


@pytest.mark.parametrize("package", CHECKED)
def test_public_docstrings_pass_numpydoc_validation(package, monkeypatch):
    monkeypatch.chdir(ROOT)  # the visitor resolves the relative file names it reports
    found = findings(package)
    assert not found, f"{len(found)} numpydoc findings:\n" + "\n".join(found)


def test_the_checker_finds_a_missing_section(tmp_path, monkeypatch):
    # The exclusions must not switch everything off: an undocumented parameter of a public
    # function is found, a private function and a property's missing Returns are not.
    (tmp_path / "pyproject.toml").write_text((ROOT / "pyproject.toml").read_text())
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "mod.py").write_text('''"""A module."""


def public(x):
    """Double a number.

    Returns
    -------
    float
        Twice ``x``.
    """
    return 2 * x


def _private(x):
    return x


class Thing:
    """A thing."""

    @property
    def size(self):
        """Its size [m]."""
        return 1.0
''')
    monkeypatch.chdir(tmp_path)
    found = findings("pkg", tmp_path)
    assert len(found) == 1 and "mod.public: PR01" in found[0], found
