"""The layers point one way (docs/architecture.md), and each DVC stage depends on the code it runs.

Both read the source, not the running program: every ``import ehil...`` anywhere in a module
(top level or inside a function) is an edge of the graph.
"""

import ast
from pathlib import Path

import pytest
import yaml
from conftest import ROOT

SRC = ROOT / "src"
# Bottom to top. A module may import its own layer and the layers below it, never one above.
LAYERS = ("foundation", "sim", "data", "models", "training", "policy", "deploy", "rollout", "evaluation", "explain",
          "ablation")
FOUNDATION = {"ehil", "ehil.config", "ehil.cpu_dispatch", "ehil.parallel", "ehil.plotting", "ehil.quiet",
              "ehil.tracking", "ehil.vocabulary"}


def layer(module: str) -> str:
    if module in FOUNDATION or module.startswith("ehil.vocabulary."):
        return "foundation"
    return module.split(".")[1]


def module_file(module: str) -> Path:
    path = SRC / Path(*module.split("."))
    return path / "__init__.py" if path.is_dir() else path.with_suffix(".py")


def ehil_modules() -> list[str]:
    return sorted(".".join(p.relative_to(SRC).with_suffix("").parts).removesuffix(".__init__")
                  for p in (SRC / "ehil").rglob("*.py"))


def imports(path: Path) -> set[str]:
    """The ehil modules a file imports (``from ehil.x import y`` counts ehil.x.y when that is a module)."""
    known = set(ehil_modules())
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("ehil")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("ehil"):
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names if f"{node.module}.{a.name}" in known}
    return {m for m in out if m in known}


def closure(path: Path) -> set[str]:
    """Every ehil module that running ``path`` can import, packages' __init__ included."""
    seen, todo = set(), list(imports(path))
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        parts = m.split(".")
        todo += [".".join(parts[:i]) for i in range(1, len(parts))]  # importing a.b.c runs a and a.b
        todo += list(imports(module_file(m)))
    return seen


def test_every_module_belongs_to_a_layer():
    assert {layer(m) for m in ehil_modules()} <= set(LAYERS)


def test_no_import_points_up_a_layer():
    upward = []
    for m in ehil_modules():
        for dep in imports(module_file(m)):
            if LAYERS.index(layer(dep)) > LAYERS.index(layer(m)):
                upward.append(f"{m} ({layer(m)}) imports {dep} ({layer(dep)})")
    assert not upward, "\n".join(upward)


def test_the_data_layer_and_the_runtime_do_not_need_the_simulator_or_training():
    assert not {m for m in closure(module_file("ehil.data.ingest")) if layer(m) == "sim"}
    runtime = closure(module_file("ehil.deploy.runtime"))
    assert not {m for m in runtime if layer(m) in ("sim", "training", "evaluation")}, sorted(runtime)
    assert not {m for m in closure(module_file("ehil.policy.controller")) if layer(m) != "policy" and
                m not in FOUNDATION}, "the control law imports only the vocabulary"


def _stages():
    """Every stage of both pipelines, the product's and the laboratory's (a foreach group's ``do``)."""
    out = {}
    for path in ("dvc.yaml", "research/dvc.yaml"):
        for name, stage in yaml.safe_load((ROOT / path).read_text())["stages"].items():
            out[f"{path}:{name}"] = stage.get("do", stage)
    return out


@pytest.mark.parametrize("name", sorted(_stages()))
def test_each_stage_depends_on_the_code_it_runs(name):
    """DVC reruns a stage when a dep changes: every module its script can import must be a dep."""
    stage = _stages()[name]
    script = ROOT / stage["cmd"].split()[1]
    deps = [d for d in stage["deps"] if not str(d).startswith("${")]
    covered = lambda f: any(f == ROOT / d or (ROOT / d) in f.parents for d in deps)  # noqa: E731
    missing = sorted(str(module_file(m).relative_to(ROOT)) for m in closure(script) if not covered(module_file(m)))
    assert covered(script), f"{name}: its script {script.relative_to(ROOT)} is not a dep"
    assert not missing, f"{name} runs code that is not among its deps: {missing}"
