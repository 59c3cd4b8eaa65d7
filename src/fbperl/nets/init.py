"""Explicit weight initialisation (thesis section 5.3.1)."""

from __future__ import annotations

from torch import nn


def init_weights(module: nn.Module) -> None:
    """Orthogonal weights and zero biases for every Linear layer; LayerNorm at (1, 0).

    Orthogonal init keeps activation scale through depth and breaks neuron symmetry
    (the URLB/ExoRL convention the thesis's codebase inherits).
    """
    for layer in module.modules():
        if isinstance(layer, nn.Linear):
            nn.init.orthogonal_(layer.weight)
            if layer.bias is not None:
                nn.init.zeros_(layer.bias)
        elif isinstance(layer, nn.LayerNorm):
            nn.init.ones_(layer.weight)
            nn.init.zeros_(layer.bias)
