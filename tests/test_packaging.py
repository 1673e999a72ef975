"""What a fresh machine needs: every import declared, a wheel that works outside the checkout.

- every third-party module imported by the package or its tests belongs to a distribution declared in
  ``pyproject.toml`` (runtime dependencies, or the ``test`` extra for tests), except the few optional
  ones listed in ``OPTIONAL`` with the reason they may be missing;
- the modules trimesh imports on our paths without requiring them itself are declared too, and a corrupt
  STL is reported as such, not as a missing module;
- a wheel built from the checkout and installed (not editable) into a clean venv runs ``profiles``,
  ``decompose`` and ``estimate`` from another directory: shipped profiles and data files are package data.
"""
from __future__ import annotations

import ast
import importlib.metadata as md
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIRST_PARTY = {"slicerplug", "costmodel", "benchmarks"}
# imported only where their absence is handled, with the reason
OPTIONAL = {
    "pyarrow": "batch writes catalog.parquet only when pyarrow is importable",
    "distributed": "the [dask] extra: only for batch --scheduler, which says how to install it",
    "UM": "Uranium: the Cura script runs inside Cura, whose Python has it",
    "cura": "Cura's own package, inside Cura",
    "PostProcessingPlugin": "Cura's plugin package, inside Cura",
}
# imported by trimesh on code paths we use, but not required by trimesh's own metadata
TRIMESH_RUNTIME = {"rtree": "rtree", "lxml": "lxml", "charset_normalizer": "charset-normalizer"}


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _declared() -> tuple[set[str], set[str]]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    name = lambda req: _norm(re.split(r"[\s\[<>=!~;]", req, maxsplit=1)[0])  # noqa: E731
    runtime = {name(r) for r in project["dependencies"]}
    test = {name(r) for r in project["optional-dependencies"]["test"]}
    return runtime, test


def _imports(folder: Path) -> dict[str, str]:
    """Top-level module -> one file importing it, for every absolute import under ``folder``."""
    local = {p.stem for p in folder.rglob("*.py")} | {p.name for p in folder.rglob("*") if p.is_dir()}
    found: dict[str, str] = {}
    for path in folder.rglob("*.py"):
        if "fakecura" in path.parts:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for n in names:
                top = n.split(".")[0]
                if top not in sys.stdlib_module_names and top not in FIRST_PARTY and top not in local:
                    found.setdefault(top, str(path.relative_to(ROOT)))
    return found


def _distribution_of(module: str) -> str:
    dists = md.packages_distributions().get(module)
    if dists:
        return _norm(dists[0])
    return _norm(module)  # compiled single-module wheels (manifold3d) are not listed by module


@pytest.mark.parametrize("folder, allowed", [("slicerplug", "runtime"), ("costmodel", "runtime"),
                                             ("tests", "runtime+test")])
def test_every_import_is_a_declared_dependency(folder, allowed):
    runtime, test = _declared()
    ok = runtime | (test if "test" in allowed else set())
    missing = {}
    for module, where in sorted(_imports(ROOT / folder).items()):
        if module in OPTIONAL:
            continue
        if _distribution_of(module) not in ok:
            missing[module] = where
    assert not missing, f"imported but not declared in pyproject.toml ({allowed}): {missing}"


def test_optional_imports_are_guarded():
    """Each OPTIONAL module is imported inside a try/except ImportError (Cura's modules: only in Cura's script)."""
    for path in (ROOT / "slicerplug").rglob("*.py"):
        if "cura" in path.parts:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        guarded = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Try) and any(
                    isinstance(h.type, ast.Name) and h.type.id in ("ImportError", "ModuleNotFoundError")
                    for h in node.handlers):
                for sub in ast.walk(node):
                    if isinstance(sub, (ast.Import, ast.ImportFrom)):
                        guarded.add(sub.lineno)
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)) and node.lineno not in guarded:
                mods = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                for m in mods:
                    if m.split(".")[0] in OPTIONAL:
                        pytest.fail(f"{path.relative_to(ROOT)}:{node.lineno} imports optional {m} unguarded")


def test_trimesh_runtime_modules_are_declared():
    runtime, _ = _declared()
    assert {d for d in TRIMESH_RUNTIME.values()} <= runtime
    for module in TRIMESH_RUNTIME:
        __import__(module)


def test_corrupt_stl_is_reported_as_corrupt(tmp_path, capsys):
    from slicerplug.cli import main

    junk = tmp_path / "junk.stl"
    junk.write_bytes(bytes(range(256)) * 40)
    assert main(["decompose", str(junk), "-o", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("slicerplug: error:") and "junk.stl" in err and "\n" not in err
    assert "No module named" not in err
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory):
    """A wheel built from the checkout, installed (not editable) into a clean venv.

    The venv sees this interpreter's site-packages for the dependencies (``--system-site-packages``), but
    its own copy of slicerplug/costmodel comes first: commands run from a folder outside the checkout
    use only what the wheel carries.
    """
    if shutil.which("git") is None:
        pytest.skip("git is needed to export a clean copy of the checkout")
    base = tmp_path_factory.mktemp("wheel")
    src = base / "src"
    # build from the files git knows (as a clean clone would), not from stray local build output
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout.split()
    for f in files:
        if (ROOT / f).is_file():
            (src / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / f, src / f)
    dist = base / "dist"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", str(src), "-w", str(dist)],
                           capture_output=True, text=True)
    if build.returncode != 0 and "No matching distribution" in build.stderr + build.stdout:
        pytest.skip("no package index to fetch the build backend from")
    assert build.returncode == 0, build.stderr[-2000:]
    wheel = next(dist.glob("slicerplug-*.whl"))
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True)
    py = venv / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)], check=True,
                   capture_output=True)
    work = base / "elsewhere"
    work.mkdir()
    shutil.copy2(ROOT / "examples" / "mushroom.stl", work / "mushroom.stl")
    return venv, work


def _run(venv: Path, work: Path, *args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    return subprocess.run([str(venv / "bin" / "slicerplug"), *args], cwd=work, env=env, capture_output=True,
                          text=True, timeout=600)


def test_wheel_imports_its_own_copy(wheel_venv):
    venv, work = wheel_venv
    out = subprocess.run([str(venv / "bin" / "python"), "-c",
                          "import slicerplug, costmodel; print(slicerplug.__file__); print(costmodel.__file__)"],
                         cwd=work, capture_output=True, text=True, check=True).stdout.split()
    assert all(str(venv) in p for p in out), out


def test_wheel_lists_shipped_profiles(wheel_venv):
    res = _run(*wheel_venv, "profiles")
    assert res.returncode == 0, res.stderr
    for name in (p.stem for p in (ROOT / "profiles").glob("*.toml")):
        assert name in res.stdout


def test_wheel_decomposes_and_estimates_outside_the_checkout(wheel_venv):
    venv, work = wheel_venv
    res = _run(venv, work, "decompose", "mushroom.stl", "-o", "out", "--quiet", "--samples", "3000")
    assert res.returncode == 0, res.stderr
    assert (work / "out" / "summary.json").is_file() and list((work / "out").glob("part_*.stl"))
    res = _run(venv, work, "estimate", "mushroom.stl", "--profile", "prusa-mk4-pla", "--json")
    assert res.returncode == 0, res.stderr
    assert '"support' in res.stdout


def test_every_first_party_import_resolves():
    """Imports inside functions are not run by importing a module: after a move, one can point nowhere.
    Every ``from slicerplug... import name`` / ``costmodel`` import of the package, its tests and the
    benchmarks must name a module that exists and a name it has."""
    import importlib
    import importlib.util

    bad = []
    files = [*(ROOT / "slicerplug").rglob("*.py"), *(ROOT / "costmodel").rglob("*.py"),
             *(ROOT / "tests").glob("*.py"), *(ROOT / "benchmarks").glob("*.py")]
    for path in files:
        if path.name == "SlicerplugCost.py":  # runs inside Cura, imports Cura's modules
            continue
        mod = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        mod = mod[: -len(".__init__")] if mod.endswith(".__init__") else mod
        pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom):
                continue
            if node.level:
                parts = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                name = ".".join(parts + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            if name.split(".")[0] not in ("slicerplug", "costmodel"):
                continue
            try:
                module = importlib.import_module(name)
            except ImportError as exc:
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno}: {exc}")
                continue
            for alias in node.names:
                if alias.name != "*" and not hasattr(module, alias.name) \
                        and importlib.util.find_spec(f"{name}.{alias.name}") is None:
                    bad.append(f"{path.relative_to(ROOT)}:{node.lineno}: {name} has no {alias.name}")
    assert not bad, "\n".join(bad)
