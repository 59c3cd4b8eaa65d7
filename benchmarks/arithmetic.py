"""How much of an update is arithmetic: FLOPs counted by torch, and this machine's GEMM rate at the update's shapes.

``flops_per_update(update, batch)`` counts one call's floating-point operations with
``torch.utils.flop_counter.FlopCounterMode`` (forward and backward; matrix products, which are
nearly all of it). ``gemm_limit(update, batch)`` records every matrix product one call dispatches
(``mm``, ``addmm``, ``bmm``, ``baddbmm`` with their shapes, strides and dtypes), replays exactly
those products on fresh tensors and returns their FLOPs per second of thread CPU time: the rate an
update would reach if it did nothing but its own GEMMs. ``share = achieved / limit`` is then the
fraction of the update's time that is arithmetic; the rest is element-wise work and overhead.
Both use the calling thread only (the benchmark runs with a fixed number of torch threads).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils.flop_counter import FlopCounterMode

_aten = torch.ops.aten
GEMMS = {_aten.mm.default, _aten.addmm.default, _aten.bmm.default, _aten.baddbmm.default}


def flops_per_update(update: Callable, batch) -> int:
    """FLOPs of one ``update(batch)`` call as torch's flop counter counts them (forward + backward)."""
    with FlopCounterMode(display=False) as counter:
        update(batch)
    return int(counter.get_total_flops())


class _GemmRecorder(TorchDispatchMode):
    """Records (op, argument specs) of every matrix product dispatched while active."""

    def __init__(self):
        super().__init__()
        self.calls: list[tuple] = []

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        if func in GEMMS:
            spec = [(tuple(a.shape), a.stride(), a.dtype, a.device) if isinstance(a, torch.Tensor) else a for a in args]
            self.calls.append((func, spec, dict(kwargs or {})))
        return func(*args, **(kwargs or {}))


def _fresh(spec):
    if not isinstance(spec, tuple):
        return spec
    shape, stride, dtype, device = spec
    if 0 in stride:  # an expanded (broadcast) operand: a dense one of the same shape does the same arithmetic
        return torch.randn(shape, dtype=dtype, device=device)
    return torch.empty_strided(shape, stride, dtype=dtype, device=device).normal_()


def gemm_limit(update: Callable, batch, repeats: int = 20) -> tuple[float, int]:
    """(FLOP/s of the update's own matrix products replayed alone, number of products per update).

    CPU only: timed with thread CPU time, so other processes on the machine do not lower it.
    """
    recorder = _GemmRecorder()
    with recorder:
        update(batch)
    products = [(func, [_fresh(a) for a in spec], kwargs) for func, spec, kwargs in recorder.calls]
    with FlopCounterMode(display=False) as counter:
        for func, args, kwargs in products:
            func(*args, **kwargs)
    flops = counter.get_total_flops()

    def replay():
        for func, args, kwargs in products:
            func(*args, **kwargs)

    for _ in range(3):
        replay()
    start = time.thread_time()
    for _ in range(repeats):
        replay()
    seconds = (time.thread_time() - start) / repeats
    return flops / seconds, len(products)
