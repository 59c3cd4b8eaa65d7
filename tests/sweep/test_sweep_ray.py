"""The sweep as Ray tasks on a local two-CPU Ray instance started here: retries after worker deaths."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from fbperl.sweep import SWEEP_JSON, SweepOptions, run_sweep, sweep_status
from tests.sweep import fakes
from tests.sweep.conftest import write_sweep

pytestmark = pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="needs the ray extra")
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def ray_instance():
    import ray

    # workers import tests.sweep.fakes by name, so they need the repository on their path
    ray.init(num_cpus=2, include_dashboard=False, runtime_env={"env_vars": {"PYTHONPATH": str(REPO)}})
    yield ray
    ray.shutdown()


def test_ray_sweep_retries_dead_workers_and_resumes(root, ray_instance):
    crash_once = "fbperl-light/point_mass_maze/random/full/seed0"
    crash_always = "fb/point_mass_maze/random/full/seed1"
    path = write_sweep(root, plan={crash_once: "crash_once", crash_always: "crash_always"},
                       resources={"max_retries": 1})
    lines = []
    outcome = run_sweep(path, SweepOptions(train_fn=fakes.fake_train, resume_fn=fakes.fake_resume, echo=lines.append))
    assert ray_instance.is_initialized()  # a Ray instance the caller started is left running
    assert outcome.states == {"fb/point_mass_maze/random/full/seed0": "finished", crash_always: "failed",
                              crash_once: "finished", "fbperl-light/point_mass_maze/random/full/seed1": "finished"}
    calls = fakes.calls(root)
    assert f"resume {crash_once} from=5" in calls  # the retry continued from the checkpoint
    assert sum(line.startswith(f"train {crash_once}") for line in calls) == 1
    runs = json.loads((root / "sweep" / SWEEP_JSON).read_text())["runs"]
    assert runs[crash_once]["attempts"] == 2 and runs[crash_always]["attempts"] == 2
    assert "WorkerCrashedError" in runs[crash_always]["failure"] or "died" in runs[crash_always]["failure"]
    # no GPU in this Ray instance: one CPU thread per run, and device=cpu
    assert all("threads=1 device=cpu" in line for line in calls if line.startswith("train"))
    assert any(line.startswith("ray: 2 CPUs, 0 GPUs") for line in lines)
    _, rows = sweep_status(root / "sweep")
    failed = next(r for r in rows if r.name == crash_always)
    assert (failed.state, failed.steps_done) == ("failed", 5)
    # rerun: the three finished runs are skipped, the crashed one resumes (and, with no crash, finishes)
    (root / "plan.json").write_text("{}")
    (root / "calls.log").unlink()
    outcome = run_sweep(path, SweepOptions(train_fn=fakes.fake_train, resume_fn=fakes.fake_resume, echo=lines.append))
    assert fakes.calls(root) == [f"resume {crash_always} from=5"]
    assert set(outcome.states.values()) == {"finished"}
