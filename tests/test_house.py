"""The house rules of the code base, read from the source with `ast` (nothing is imported):

- a stage imports no other stage: what two stages share lives in minav_core (or stages/common.py);
  stages/cli.py, the `minav` command, imports every stage to dispatch to it;
- a benchmark imports no stage: it times or reuses minav_core, which the stages run;
- every module a benchmark or script imports exists (a script beside it, the project's, or installed);
- minav_core and stages have no import circle, counting the imports inside functions;
- in dvc.yaml, fqe-select depends on no simulator, evaluation or run-time code or params, and
  train on no run-time setting (the ship stage attaches those: minav_core/ship.py).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED_STAGE_MODULES = {"stages", "stages.common"}  # the package itself and what every stage shares
DISPATCHER = "stages.cli"  # the `minav` command: one subcommand per stage


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(path: Path, source: str | None = None, root: Path = ROOT) -> set[str]:
    """Every module an `import` or `from ... import` anywhere in the file names (inside functions
    too, but not under `if TYPE_CHECKING:`, which never runs); `from a import b` counts as both
    `a` and `a.b` (b may be a module)."""
    tree = ast.parse(path.read_text() if source is None else source, filename=str(path))
    for node in ast.walk(tree):  # type-checking-only imports: drop them before walking
        if isinstance(node, ast.If) and getattr(node.test, "id", getattr(node.test, "attr", None)) == "TYPE_CHECKING":
            node.body = []
    own = module_name(path, root)
    package = own if path.name == "__init__.py" else own.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the file's package, level - 1 packages up
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names if alias.name != "*")
    return found


def project_modules(*folders: str, root: Path = ROOT) -> dict[str, Path]:
    return {module_name(p, root): p for folder in folders for p in sorted((root / folder).rglob("*.py"))}


def stage_imports_of_stages(path: Path, stages: set[str], source: str | None = None) -> list[str]:
    """The other stage modules the stage file imports (stages.common and the package aside)."""
    own = module_name(path)
    return sorted(m for m in imported_modules(path, source) & stages if m not in SHARED_STAGE_MODULES and m != own)


def stage_imports_in_benchmark(path: Path, source: str | None = None) -> list[str]:
    return sorted(m for m in imported_modules(path, source) if m == "stages" or m.startswith("stages."))


def import_circles(modules: dict[str, Path], root: Path = ROOT) -> list[list[str]]:
    """The strongly connected components (more than one module) of the project's import graph."""
    def resolve(name: str) -> str | None:  # a.b.c -> the nearest enclosing project module
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph = {m: {r for r in map(resolve, imported_modules(p, root=root)) if r is not None and r != m}
             for m, p in modules.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    circles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return circles


def test_no_stage_imports_another_stage():
    stages = project_modules("stages")
    assert len(stages) > 10 and DISPATCHER in stages
    found = {m: stage_imports_of_stages(p, set(stages)) for m, p in stages.items() if m != DISPATCHER}
    assert {m: other for m, other in found.items() if other} == {}, "move what the stages share into minav_core"


def test_no_benchmark_imports_a_stage():
    benchmarks = sorted((ROOT / "benchmarks").rglob("*.py"))
    assert len(benchmarks) > 10
    found = {p.name: stage_imports_in_benchmark(p) for p in benchmarks}
    assert {name: m for name, m in found.items() if m} == {}, "benchmarks reuse minav_core, which the stages run"


OPTIONAL_IN_BENCHMARKS = {"d3rlpy"}  # bench_train.py compares against it where it is installed


def missing_imports(path: Path, source: str | None = None) -> list[str]:
    """The top-level modules `path` imports that are neither a script of benchmarks/ or scripts/
    (the scripts put those folders on sys.path), the project's nor installed."""
    import importlib.util

    tops = {m.partition(".")[0] for m in imported_modules(path, source)}
    return sorted(t for t in tops - OPTIONAL_IN_BENCHMARKS - {"minav_core", "stages", "tests"}
                  if not any((ROOT / d / f"{t}.py").exists() for d in ("benchmarks", "scripts"))
                  and importlib.util.find_spec(t) is None)


def test_every_script_imports_what_exists():
    scripts = sorted((ROOT / "benchmarks").glob("*.py")) + sorted((ROOT / "scripts").glob("*.py"))
    assert len(scripts) > 10
    found = {p.name: missing_imports(p) for p in scripts}
    assert {name: m for name, m in found.items() if m} == {}, "a script imports a module that is gone"


def test_no_import_circles():
    assert import_circles(project_modules("minav_core", "stages")) == []


def test_the_checks_see_what_they_forbid(tmp_path):
    """Each check finds a violation in a made-up file: module-level, inside a function, relative."""
    stages = set(project_modules("stages"))
    train = ROOT / "stages/train.py"
    assert stage_imports_of_stages(train, stages, "def f():\n    from stages.fqe_select import ship\n") == ["stages.fqe_select"]
    assert stage_imports_of_stages(train, stages, "from stages import evaluate, common\n") == ["stages.evaluate"]
    assert stage_imports_of_stages(train, stages, "from . import navigate\n") == ["stages.navigate"]
    assert stage_imports_of_stages(train, stages, "from stages.common import stage\n") == []
    bench = ROOT / "benchmarks/bench_eval.py"
    assert stage_imports_in_benchmark(bench, "import stages.evaluate as ev\n") == ["stages.evaluate"]
    assert stage_imports_in_benchmark(bench, "from minav_core.eval_runner import run_policies\n") == []
    assert missing_imports(bench, "from rerun_gone import measured_row\n") == ["rerun_gone"]
    assert missing_imports(bench, "from machine import publish\nimport minav_core.evaluate\n") == []
    (tmp_path / "pkg").mkdir()
    a, b = tmp_path / "pkg/a.py", tmp_path / "pkg/b.py"
    a.write_text("def f():\n    from pkg import b\n")
    b.write_text("from pkg.a import f\n")
    assert import_circles(project_modules("pkg", root=tmp_path), root=tmp_path) == [["pkg.a", "pkg.b"]]
    b.write_text("import pkg\n")  # the package, not a.py: no circle
    assert import_circles(project_modules("pkg", root=tmp_path), root=tmp_path) == []


def _dvc_stage(name: str) -> dict:
    import yaml

    return yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"][name]


def test_selection_and_training_depend_on_no_simulator_or_run_time_setting():
    from minav_core.ship import LOCALIZER_KEYS

    run_time_code = {"minav_core/evaluate.py", "minav_core/deploy.py", "minav_core/localize.py", "minav_core/waypoints.py",
                     "minav_core/arrival.py", "minav_core/controllers.py", "minav_core/navmetrics.py", "minav_core/unblock.py"}
    select = _dvc_stage("fqe-select")
    assert [d for d in select["deps"] if d.startswith("minav_core/sim") or d in run_time_code] == []
    sections = {"world", "camera", "robot", "odometer", "evaluate", "arrival", "unblock", "map", "pursuit"}
    assert [p for p in select["params"] if p.split(".")[0] in sections or p in ("fqe", "fqe.measure_sr")] == []
    train_params = set(_dvc_stage("train")["params"])
    assert "map" not in train_params and not train_params & {f"map.{k}" for k in LOCALIZER_KEYS}
    ship_params = set(_dvc_stage("ship")["params"])
    assert {"arrival", "unblock"} | {f"map.{k}" for k in LOCALIZER_KEYS} == ship_params


def test_every_map_setting_is_a_parameter_of_the_stage_that_reads_it():
    """The map stage builds the map from every map.* key but the run-time ones, which ship
    copies into the artifact: a key in neither would change nothing that `dvc repro` reruns."""
    from minav_core.config import MapConfig
    from minav_core.ship import LOCALIZER_KEYS

    built = {p.removeprefix("map.") for p in _dvc_stage("map")["params"] if p.startswith("map.")}
    assert built | set(LOCALIZER_KEYS) == set(MapConfig.model_fields)
    assert built & set(LOCALIZER_KEYS) == {"thumbnail_size"}  # the map's thumbnails and the live goal images' alike
