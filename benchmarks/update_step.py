"""Update-step throughput: the library's FBAgent.update vs. a naive eager reference of the same maths.

    python benchmarks/update_step.py [--quick] [--agents fb fbperl-light fbperl-reg]
                                     [--net thesis|small|demo] [--device auto|cpu|cuda]
                                     [--steps N] [--warmup W] [--compile] [--profile] [key=value ...]

For each agent it builds the library agent (``fbperl.agents.make_agent``) and the naive reference
(``benchmarks/naive_fb.py``) from the same config, feeds both the same random batches (size 512
unless ``batch_size=...``, walker-sized: 24-dim states, 6-dim actions, resident on the device), runs
``W`` warm-up updates outside the timed region, then times ``N`` updates of each in alternating
rounds (so a change in machine load hits both alike) and prints updates/s and their ratio, both
measured in this run. ``--quick``: 2 warm-up + 6 timed updates each, and ``net=small`` unless
``--net`` is given (about 2 minutes on 2 CPU cores). ``--profile`` prints the top of a
torch.profiler table and of a cProfile of the library's update for the first agent.

``--compile`` adds a third column: the library agent with ``compile=true`` (torch.compile of the loss
computations; compilation happens in the warm-up and its time is printed), timed in the same
alternating rounds, and its ratio to the eager library agent. ``compile=true`` (and ``cuda_graphs=true``)
also work as plain overrides: they then apply to the library agent of the main columns.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from naive_fb import NaiveFB  # noqa: E402

from fbperl.agents import config_for, make_agent  # noqa: E402
from fbperl.batch import Batch  # noqa: E402
from fbperl.config import parse_overrides, set_key, validate  # noqa: E402
from fbperl.train.setup import configure_torch  # noqa: E402

OBS_DIM, ACTION_DIM = 24, 6  # walker


def make_batches(n: int, batch_size: int, device: torch.device, seed: int = 0) -> list[Batch]:
    g = torch.Generator().manual_seed(seed)
    return [Batch(obs=torch.randn(batch_size, OBS_DIM, generator=g),
                  action=torch.rand(batch_size, ACTION_DIM, generator=g) * 2 - 1,
                  next_obs=torch.randn(batch_size, OBS_DIM, generator=g),
                  discount=torch.ones(batch_size)).to(device) for _ in range(n)]


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def timed(update, batches: list[Batch], steps: int, device: torch.device, start_index: int = 0) -> tuple[float, float]:
    """(wall seconds, process CPU seconds) for ``steps`` calls of ``update``, the device drained before and after."""
    _sync(device)
    wall, cpu = time.perf_counter(), time.process_time()
    for i in range(steps):
        update(batches[(start_index + i) % len(batches)])
    _sync(device)
    return time.perf_counter() - wall, time.process_time() - cpu


def _config(name: str, net: str, overrides: list[str], **forced):
    cfg = config_for(name, net)
    for key, value in [*parse_overrides(overrides), *forced.items()]:
        set_key(cfg, key, value)
    validate(cfg)
    return cfg


def benchmark_agent(name: str, net: str, overrides: list[str], device: torch.device,
                    steps: int, warmup: int, rounds: int, compiled: bool = False) -> dict:
    """Updates per wall second and CPU seconds per update, library and naive (and compiled), in alternating rounds."""
    cfg = _config(name, net, overrides, **({"compile": False, "cuda_graphs": False} if compiled else {}))
    if device.type == "cuda":
        configure_torch(cfg.train, device, net)  # TF32 as in training (CPU threads stay those of --threads)
    batches = make_batches(4, cfg.agent.batch_size, device)
    impls = {"ours": make_agent(cfg, OBS_DIM, ACTION_DIM, device=str(device)).update,
             "naive": NaiveFB(cfg, OBS_DIM, ACTION_DIM, device=device).update}
    out: dict = {}
    if compiled:
        compiled_agent = make_agent(_config(name, net, overrides, compile=True), OBS_DIM, ACTION_DIM, device=str(device))
        impls["compiled"] = compiled_agent.update
    for label, update in impls.items():
        if label == "compiled":
            out["compile_s"] = timed(update, batches, 1, device)[0]  # first call: tracing and code generation
            out["compile_mode"] = compiled_agent.compile_mode or "eager (fell back)"
        timed(update, batches, warmup, device)
    per_round = [steps // rounds + (r < steps % rounds) for r in range(rounds)]
    totals = {label: [0.0, 0.0] for label in impls}
    for r, n in enumerate(per_round):
        order = list(impls.items())
        for label, update in order if r % 2 == 0 else order[::-1]:
            wall, cpu = timed(update, batches, n, device, start_index=r)
            totals[label][0] += wall
            totals[label][1] += cpu
    for label, (wall, cpu) in totals.items():
        out[f"{label}_rate"], out[f"{label}_cpu"] = steps / wall, cpu / steps
    return out


def profile_agent(name: str, net: str, overrides: list[str], device: torch.device, steps: int) -> None:
    """torch.profiler (ops by self CPU time) and cProfile (Python functions by own time) of ``steps`` updates."""
    cfg = config_for(name, net)
    for key, value in parse_overrides(overrides):
        set_key(cfg, key, value)
    agent = make_agent(cfg, OBS_DIM, ACTION_DIM, device=str(device))
    batches = make_batches(4, cfg.agent.batch_size, device)
    timed(agent.update, batches, 2, device)
    activities = [torch.profiler.ProfilerActivity.CPU]
    if device.type == "cuda":
        activities.append(torch.profiler.ProfilerActivity.CUDA)
    with torch.profiler.profile(activities=activities) as prof:
        timed(agent.update, batches, steps, device)
    sort = "self_cuda_time_total" if device.type == "cuda" else "self_cpu_time_total"
    print(f"\ntorch.profiler, {name} net={net}, {steps} updates (top 15 by {sort}):")
    print(prof.key_averages().table(sort_by=sort, row_limit=15))
    profiler = cProfile.Profile()
    profiler.enable()
    timed(agent.update, batches, steps, device)
    profiler.disable()
    out = io.StringIO()
    pstats.Stats(profiler, stream=out).sort_stats("tottime").print_stats(15)
    print(f"cProfile, {name} net={net}, {steps} updates (top 15 by own time):")
    print("\n".join(line for line in out.getvalue().splitlines() if line.strip())[:6000])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 warm-up + 6 timed updates, net=small by default")
    parser.add_argument("--agents", nargs="+", default=["fb", "fbperl-light", "fbperl-reg"])
    parser.add_argument("--net", choices=["thesis", "small", "demo"], default=None, help="size preset (default thesis)")
    parser.add_argument("--device", default="auto", help="auto | cpu | cuda[:i]")
    parser.add_argument("--steps", type=int, default=None, help="timed updates per implementation (default 30)")
    parser.add_argument("--warmup", type=int, default=None, help="untimed updates first (default 5)")
    parser.add_argument("--threads", type=int, default=0, help="torch CPU threads (default: torch's choice)")
    parser.add_argument("--compile", action="store_true", help="add a compile=true column (compiled vs eager ratio)")
    parser.add_argument("--profile", action="store_true", help="also profile the library's update (first agent)")
    parser.add_argument("overrides", nargs="*", help="config key=value applied to both implementations")
    args = parser.parse_args()

    net = args.net or ("small" if args.quick else "thesis")
    steps = args.steps or (6 if args.quick else 30)
    warmup = args.warmup if args.warmup is not None else (2 if args.quick else 5)
    rounds = min(steps, 3)
    if args.threads:
        torch.set_num_threads(args.threads)
    device = torch.device("cuda" if args.device == "auto" and torch.cuda.is_available()
                          else "cpu" if args.device == "auto" else args.device)
    label = torch.cuda.get_device_name(device) if device.type == "cuda" else f"CPU, {torch.get_num_threads()} threads"
    print(f"update step, net={net}, {label}, torch {torch.__version__}; "
          f"{warmup} warm-up + {steps} timed updates each, in {rounds} alternating rounds")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else 0.0
    if device.type == "cpu" and load > (os.cpu_count() or 1):
        print(f"note: load average {load:.1f} on {os.cpu_count()} cores; other processes share the CPU, so "
              "wall rates are noisy (CPU s/update less so; --threads 1 avoids oversubscription)")
    rows = []
    for name in args.agents:
        rows.append((name, benchmark_agent(name, net, args.overrides, device, steps, warmup, rounds, args.compile)))
        note = f" (compile: {rows[-1][1]['compile_s']:.0f} s, mode {rows[-1][1]['compile_mode']})" if args.compile else ""
        print(f"  {name}: done{note}", flush=True)
    # CPU seconds per update are robust to other processes sharing the cores; wall rates are what a run sees
    on_cpu = device.type == "cpu"
    header = "| agent | fbperl updates/s | naive updates/s | speed-up |"
    if args.compile:
        header += " compiled updates/s | compiled / eager |"
    if on_cpu:
        header += " fbperl CPU s/update | naive CPU s/update | speed-up (CPU time) |"
        if args.compile:
            header += " compiled CPU s/update |"
    print("\n" + header)
    print("|" + "---|" * (header.count("|") - 1))
    for name, r in rows:
        line = f"| {name} | {r['ours_rate']:.3g} | {r['naive_rate']:.3g} | {r['ours_rate'] / r['naive_rate']:.2f}x |"
        if args.compile:
            line += f" {r['compiled_rate']:.3g} | {r['compiled_rate'] / r['ours_rate']:.2f}x |"
        if on_cpu:
            line += f" {r['ours_cpu']:.3g} | {r['naive_cpu']:.3g} | {r['naive_cpu'] / r['ours_cpu']:.2f}x |"
            if args.compile:
                line += f" {r['compiled_cpu']:.3g} |"
        print(line)
    if args.profile:
        profile_agent(args.agents[0], net, args.overrides, device, max(2, steps // 3))


if __name__ == "__main__":
    main()
