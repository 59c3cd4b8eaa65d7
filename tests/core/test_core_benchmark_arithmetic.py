"""benchmarks/arithmetic.py: the FLOP count and the GEMM replay behind update_step.py's share-of-limit figures."""

from __future__ import annotations

import torch

from tests.benchmark_modules import load_benchmark


def _arithmetic():
    return load_benchmark("arithmetic")


def test_flops_and_gemm_replay_of_a_known_update():
    arithmetic = _arithmetic()
    weight = torch.randn(5, 6, requires_grad=True)

    def update(x):  # one product forward (2*4*5*6 FLOPs), two backward (only weight needs grad: one)
        (x @ weight).sum().backward()

    x = torch.randn(4, 5)
    # forward 4x5 @ 5x6 = 240 FLOPs; backward: grad_weight = x^T @ grad_out, 5x4 @ 4x6 = 240 FLOPs
    assert arithmetic.flops_per_update(update, x) == 480
    rate, products = arithmetic.gemm_limit(update, x, repeats=3)
    assert products == 2 and rate > 0
