"""The registries: a new objective (and with it a method) is one module plus a registry entry, and runs
end to end with no change to the pipeline, CLI or report code; tasks come from their families; and the modules
of ``src/lerp`` import one way: no module imports one that imports it back."""

import ast
import importlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from lerp import preference_loss, resolve
from lerp.envs import families, get_task, task_spaces
from lerp.methods import methods
from lerp.pipeline.registry import STAGES
from lerp.pipeline.stage import RunOptions

objectives_module = importlib.import_module("lerp.rewards.objectives")

PLUGIN = '''
import torch
from lerp.rewards.objectives import Objective

OBJECTIVE = Objective("half", "a test objective: every pair weight 0.5",
                      lambda ctx: torch.full_like(ctx.eta_better, 0.5), needs_eta_order=False)
'''


@pytest.fixture
def half_objective(tmp_path, monkeypatch):
    (tmp_path / "half_objective.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(objectives_module, "_PLUGINS", (*objectives_module._PLUGINS, "half_objective"))
    objectives_module.objectives.cache_clear()
    methods.cache_clear()
    yield
    objectives_module.objectives.cache_clear()
    methods.cache_clear()


def test_a_plugin_objective_is_a_method_that_runs_end_to_end(half_objective, tmp_path, capsys):
    from lerp.pipeline import run_all

    assert "half" in methods() and methods()["half"].objective == "half"
    got = preference_loss(np.array([2.0]), np.array([1.0]), np.array([0.1]), np.array([0.2]), "half")
    assert got[0] == pytest.approx(math.log1p(math.exp(-0.5)))
    cfg = resolve("CartPole-v1", "smoke", method="half")
    assert cfg.reward.objective == "half"
    report = run_all(tmp_path / "run", cfg)
    assert report["method"] == "half" and report["rl"] is not None
    model = json.loads((tmp_path / "run" / "reward" / "model.json").read_text())
    assert model["objective"] == "half"
    metrics_line = [ln for ln in capsys.readouterr().out.splitlines() if "reward: pref_acc_entire" in ln]
    assert len(metrics_line) == 1 and "nan" not in metrics_line[0]  # sets it cannot measure are left out


def test_every_stage_names_code_that_is_there(tmp_path):
    """A declared stage names its code as ``"module:function"`` (the registries import no torch): each resolves
    to a function, and the demos stage's reading of a user's file too."""
    assert {"demonstrator", "reward", "gail", "airl", "me-irl", "ssrr_noise", "ssrr_reward", "giril"} <= set(STAGES)
    for stage in STAGES.values():
        assert isinstance(stage.run, str) and callable(stage.code()), stage.name
    (tmp_path / "demos.npz").write_bytes(b"demonstrations")
    record, inputs = STAGES["demos"].record(resolve("CartPole-v1", "smoke"), RunOptions(str(tmp_path / "demos.npz")))
    assert record["source"] == "file" and inputs == ()


def test_every_task_comes_from_a_family_with_supported_spaces():
    for fam in families().values():
        for name, spec in fam.tasks.items():
            assert spec.family == fam.name and get_task(name) is spec
    obs, act = task_spaces("CartPole-v1")
    assert act.n == 2 and obs.shape == (4,)
    assert get_task("ALE/Pong-v5").family == "atari" and len(families()["atari"].tasks) == 7
    with pytest.raises(Exception, match="unknown task 'ALE/Breakout-v5'"):
        get_task("ALE/Breakout-v5")


def test_mujoco_writes_no_log_file_into_the_working_folder(tmp_path):
    """MuJoCo's default warning handler appends to MUJOCO_LOG.TXT in the working folder; once lerp has made a
    MuJoCo environment, warnings go to stderr instead (and the 'settotalmass' notice is dropped)."""
    import subprocess
    import sys

    warn = ("import mujoco\n"
            "mujoco.MjModel.from_xml_string('<mujoco><compiler settotalmass=\"1\"/><worldbody><body>"
            "<geom size=\"1\"/><joint type=\"free\"/></body></worldbody></mujoco>')\n")
    (tmp_path / "bare").mkdir()
    (tmp_path / "lerp").mkdir()
    bare = subprocess.run([sys.executable, "-c", warn], cwd=tmp_path / "bare", capture_output=True, timeout=120)
    assert bare.returncode == 0 and (tmp_path / "bare" / "MUJOCO_LOG.TXT").exists()  # the default, for contrast
    code = "from lerp.envs import make_env\nmake_env('Hopper-v5').reset(seed=0)\n" + warn
    res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path / "lerp", capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    assert not (tmp_path / "lerp" / "MUJOCO_LOG.TXT").exists()


def _module_imports() -> dict[str, set[str]]:
    """The modules of lerp each module imports, read from its source: imports at the top and inside functions
    alike (those under ``if TYPE_CHECKING:`` do not run). ``from P import x`` imports the module ``P.x`` where
    there is one, else ``P``."""
    import lerp

    root = Path(lerp.__file__).parent
    files = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        files[".".join(parts[:-1] if is_package else parts)] = (path, is_package)

    def known(name: str) -> str | None:
        while name and name not in files:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {}
    for name, (path, is_package) in files.items():
        tree = ast.parse(path.read_text(), str(path))
        typing_only = {id(n) for block in ast.walk(tree) if isinstance(block, ast.If)
                       and "TYPE_CHECKING" in ast.unparse(block.test) for stmt in block.body for n in ast.walk(stmt)}
        package = name if is_package else name.rpartition(".")[0]
        targets: set[str | None] = set()
        for node in ast.walk(tree):
            if id(node) in typing_only:
                continue
            if isinstance(node, ast.Import):
                targets.update(known(alias.name) for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*up, *([node.module] if node.module else [])])
                for alias in node.names:
                    targets.add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in files else known(base))
        graph[name] = {t for t in targets if t is not None and t != name}
    return graph


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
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
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_module_imports_one_that_imports_it_back():
    graph = _module_imports()
    assert {"lerp.pipeline.method", "lerp.stack", "lerp.cli"} <= set(graph)
    assert "lerp.pipeline.stage" in graph["lerp.pipeline.stages"]  # the reading sees through the package
    circles = _circles(graph)
    assert not circles, "import circles: " + "; ".join(
        " <-> ".join(c) + " (" + ", ".join(f"{a} imports {b}" for a in c for b in sorted(graph[a]) if b in c) + ")"
        for c in circles)



def test_no_module_of_the_pipeline_imports_the_analysis():
    """The analysis reads run folders through the pipeline, so no module of ``lerp.pipeline`` (which writes
    each run's report) imports one of ``lerp.analysis``: at the top, inside a function or for type checking."""
    import lerp

    root = Path(lerp.__file__).parent
    files = sorted((root / "pipeline").rglob("*.py"))
    assert {"runner.py", "report.py"} <= {f.name for f in files}
    upward = []
    for path in files:
        package = ["lerp", *path.relative_to(root).parent.parts]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = package[: len(package) - node.level + 1] if node.level else []
                names = [".".join([*base, *([node.module] if node.module else [])])]
                names += [f"{names[0]}.{alias.name}" for alias in node.names]
            else:
                continue
            upward += [f"{path.relative_to(root.parent)}:{node.lineno} imports {n}" for n in names
                       if n == "lerp.analysis" or n.startswith("lerp.analysis.")]
    assert not upward, "the pipeline imports the analysis: " + "; ".join(sorted(set(upward)))
