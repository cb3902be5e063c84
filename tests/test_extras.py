"""Each extra installs what its examples import.

Every script in ``examples/`` names its extra (``Needs: pip install 'zonoenv[X]'``).
Its imports (every ``import`` in the file, inside functions too) are mapped to the
distributions that provide them, and each must be in the closure of the core
requirements plus that extra, resolved through the installed packages' own
requirements (with their markers and extras): what ``pip install 'zonoenv[X]'``
brings into a fresh venv. The ``rllib`` extra once lacked torch, which RLlib's
default module needs, so ``examples/train_rllib.py`` failed on a fresh venv.
"""

from __future__ import annotations

import ast
import re
import sys
from functools import cache
from importlib import metadata
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
OWN = {"zonoenv", "controllers", "tests"}


def _imports(path: Path) -> set[str]:
    """The top-level names of every absolute import in ``path``."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names - OWN - set(sys.stdlib_module_names)


def _extra_of(path: Path) -> str:
    m = re.search(r"Needs: pip install 'zonoenv\[(\w+)\]'", path.read_text(encoding="utf-8"))
    assert m, f"{path.name}: its docstring names no extra (Needs: pip install 'zonoenv[X]')"
    return m.group(1)


def _project_requirements(extra: str, seen: frozenset[str] = frozenset()) -> list[Requirement]:
    """The core requirements and those of ``extra`` (self-references expanded)."""
    reqs = [Requirement(r) for r in PROJECT["dependencies"]]
    for text in PROJECT["optional-dependencies"][extra]:
        req = Requirement(text)
        if canonicalize_name(req.name) == "zonoenv":
            for inner in sorted(req.extras - seen):
                reqs += _project_requirements(inner, seen | {extra})
        else:
            reqs.append(req)
    return reqs


@cache
def _requires(name: str, extras: frozenset[str]) -> tuple[Requirement, ...]:
    """What installed distribution ``name`` requires with ``extras`` (markers evaluated)."""
    try:
        texts = metadata.requires(name) or []
    except metadata.PackageNotFoundError:
        return ()
    out = []
    for text in texts:
        req = Requirement(text)
        markers = req.marker is None or any(req.marker.evaluate({"extra": e}) for e in extras)
        if markers or req.marker.evaluate({"extra": ""}):
            out.append(req)
    return tuple(out)


def _closure(reqs: list[Requirement]) -> set[str]:
    """Canonical names of every distribution that ``reqs`` pull in."""
    seen: set[str] = set()
    todo = [r for r in reqs if r.marker is None or r.marker.evaluate({"extra": ""})]
    while todo:
        req = todo.pop()
        name = canonicalize_name(req.name)
        key = f"{name}[{','.join(sorted(req.extras))}]"
        if key in seen:
            continue
        seen.add(key)
        seen.add(name)
        todo += _requires(name, frozenset(req.extras))
    return {s for s in seen if "[" not in s}


@cache
def _distributions() -> dict[str, list[str]]:
    return metadata.packages_distributions()


def _providers(module: str) -> set[str]:
    return {canonicalize_name(d) for d in _distributions().get(module, [])}


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_an_examples_extra_installs_every_package_it_imports(path):
    extra = _extra_of(path)
    assert extra in PROJECT["optional-dependencies"], (path.name, extra)
    closure = _closure(_project_requirements(extra))
    for module in sorted(_imports(path)):
        providers = _providers(module)
        assert providers, f"{path.name} imports {module}, which no installed distribution has"
        assert providers & closure, (
            f"{path.name} imports {module} ({sorted(providers)}), "
            f"which pip install 'zonoenv[{extra}]' does not install"
        )


def test_the_rllib_extra_brings_torch_for_rllibs_default_module():
    closure = _closure(_project_requirements("rllib"))
    assert {"ray", "torch"} <= closure


def test_torch_is_pinned_the_same_wherever_it_is_named():
    pins = set()
    for extra, reqs in PROJECT["optional-dependencies"].items():
        for text in reqs:
            req = Requirement(text)
            if canonicalize_name(req.name) == "torch":
                pins.add(str(req.specifier))
                assert str(req.specifier).startswith("=="), extra
    assert len(pins) == 1, pins
