"""The architecture is checked, and the checks can fail.

``make test`` runs ``lint-imports`` on the contracts in pyproject.toml; here a copy of the tree with
one forbidden import added must break the contract it violates.  The rest are rules that
import-linter cannot state: no layer reaches into another's private modules, and a function-local
import only defers a heavy optional module, saying why.
"""

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).parent / "lint-imports"
DEFERRED = ("mitsuba", "drjit", "matplotlib", "distributed", "dask", "pandas")


def _sources(*packages: str):
    for package in packages:
        yield from sorted((ROOT / package).rglob("*.py"))


def _lint_copy(tmp_path: Path, edit: tuple[str, str] | None) -> subprocess.CompletedProcess:
    """lint-imports on a copy of the tree, with ``edit = (file, line to append)`` applied."""
    for name in ("rig", "pipeline"):
        shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    if edit is not None:
        path = tmp_path / edit[0]
        path.write_text(path.read_text() + "\n" + edit[1] + "\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    return subprocess.run([str(LINT_IMPORTS), "--no-cache"], cwd=tmp_path, env=env, capture_output=True, text=True)


@pytest.mark.skipif(not LINT_IMPORTS.exists(), reason="import-linter is a test extra")
@pytest.mark.parametrize(
    ("edit", "broken"),
    [
        (None, None),
        (("pipeline/edges.py", "import rig.core"), "pipeline imports no rig"),
        (("rig/core/_json.py", "import rig.cli"), "rig is layered"),
        (("rig/evaluate/_score.py", "import rig.render"), "evaluation runs without a renderer"),
        (("rig/sim/_camera.py", "import mitsuba"), "only rig.render._mitsuba imports mitsuba"),
        (("rig/report/_html.py", "import distributed"), "only the sweep layer uses Dask"),
        (("rig/sim/_motion.py", "from rig.sim import _trial"), "no import cycle among the modules"),
        (("rig/evaluate/_score.py", "import rig.sim._camera"), "private modules are imported only inside"),
    ],
    ids=[
        "as committed",
        "pipeline imports rig",
        "core imports cli",
        "evaluate imports render",
        "mitsuba in sim",
        "dask in report",
        "a cycle in sim",
        "evaluate reaches into sim",
    ],
)
def test_a_forbidden_import_breaks_its_contract(tmp_path, edit, broken):
    result = _lint_copy(tmp_path, edit)
    out = result.stdout + result.stderr
    if broken is None:
        assert result.returncode == 0, out
        assert "BROKEN" not in out
    else:
        assert result.returncode == 1, out
        assert [line for line in out.splitlines() if line.startswith(broken) and line.endswith("BROKEN")], out


def _module_of(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts)


def _imported_modules(tree: ast.AST, module: str):
    package = module.rsplit(".", 1)[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            yield node, target, [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            for a in node.names:
                yield node, a.name, []


def _is_module(name: str) -> bool:
    return (ROOT / Path(*name.split("."))).with_suffix(".py").exists()


def test_no_layer_reaches_into_another_layers_private_modules():
    """Private modules are imported only inside their package; private names not outside their module."""
    offences = []
    for path in _sources("rig", "pipeline", "benchmarks"):
        module = _module_of(path)
        for node, target, names in _imported_modules(ast.parse(path.read_text()), module):
            parts = target.split(".")
            private = next((i for i, p in enumerate(parts) if p.startswith("_") and p != "__future__"), None)
            if private is not None and not module.startswith(".".join(parts[:private]) + "."):
                offences.append(f"{path.relative_to(ROOT)}:{node.lineno} imports {target}")
            offences += [
                f"{path.relative_to(ROOT)}:{node.lineno} imports private {n} from {target}"
                for n in names
                if n.startswith("_") and n != "__version__" and not _is_module(f"{target}.{n}")
            ]
    assert not offences, "\n".join(offences)


def test_function_local_imports_only_defer_heavy_modules_and_say_why():
    offences = []
    for path in _sources("rig", "pipeline"):
        lines = path.read_text().splitlines()
        for fn in ast.walk(ast.parse("\n".join(lines))):
            if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            for node in ast.walk(fn):
                if isinstance(node, ast.Import | ast.ImportFrom):
                    name = node.module if isinstance(node, ast.ImportFrom) else node.names[0].name
                    where = f"{path.relative_to(ROOT)}:{node.lineno}"
                    if (name or "").split(".")[0] not in DEFERRED:
                        offences.append(f"{where}: {name} is not a heavy optional module; import it at the top")
                    elif "#" not in lines[node.lineno - 1]:
                        offences.append(f"{where}: a deferred import needs a one-line reason")
    assert not offences, "\n".join(offences)
