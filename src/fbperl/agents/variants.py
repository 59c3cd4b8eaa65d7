"""Baselines, ablations and regularisation variants (issue 7), registered as agent presets.

Each preset starts from the ``fb`` (original FB, Table 5.2 "Reference") or ``fbperl-light``
("Ours") preset and flips the switches that define it; only HILP and PSM have their own agent class.
The table in docs/agents.md explains every mapping onto FB.
"""

from __future__ import annotations

import dataclasses

from fbperl.agents.registry import _fb, _fbperl_light, _reference_fb_arch, register_agent
from fbperl.config import Config, NetworkConfig

_THESIS_NET = NetworkConfig()  # the FB-PERL ("Ours") architecture: source of the transformer F / B sizes
_F_TRANSFORMER = ("f_hidden_dim", "f_layers", "f_heads", "f_dropout", "f_tokens")
_B_TRANSFORMER = ("b_hidden_dim", "b_layers", "b_heads", "b_dropout")

JEEN = "Jeen et al. 2024, 'Zero-shot RL from low-quality data' (enjeeneer/zero-shot-rl)"
XU = "Xu et al. 2023, 'Offline RL with no OOD actions: in-sample learning via implicit value regularization'"
PSM = ("Agarwal, Sikchi, Stone et al. 2024, 'Proto successor measure' (released code agarwalsiddhant10/PSM; "
       "port amsks/factored-fb-internal agents/psm)")


def _conservative(base: Config, kind: str) -> Config:
    """The CQL-style penalty of Jeen et al. with the Lagrange multiplier tuned to the gap 50."""
    a = base.agent
    a.conservative, a.conservative_actions, a.conservative_target_gap = kind, 12, 50.0
    a.conservative_alpha_fixed = False
    return base


def _vcfb() -> Config:
    return _conservative(_fb(), "value")


def _mcfb() -> Config:
    return _conservative(_fb(), "measure")


def _with_transformer(cfg: Config, part: str, fields: tuple[str, ...]) -> Config:
    setattr(cfg.arch, f"{part}_arch", "transformer")
    for name in fields:
        setattr(cfg.arch, name, getattr(_THESIS_NET, name))
    return cfg


def _fb_ftransformer() -> Config:
    return _with_transformer(_fb(), "f", _F_TRANSFORMER)


def _fb_btransformer() -> Config:
    return _with_transformer(_fb(), "b", _B_TRANSFORMER)


def _fb_singleq() -> Config:
    cfg = _fb()
    cfg.agent.q_heads = 1
    return cfg


def _fb_singleq_conservative() -> Config:
    return _conservative(_fb_singleq(), "value")


def _fbperl_cql() -> Config:
    return _conservative(_fbperl_light(), "value")


def _hilp() -> Config:
    """HILP's hyper-parameters; every source is cited in the docstring of fbperl.agents.hilp."""
    cfg = Config(agent_name="hilp", arch=dataclasses.replace(_reference_fb_arch(), b_hidden_dim=512, b_layers=2))
    a = cfg.agent
    a.q_heads, a.optimizer, a.lr_scheduler, a.weight_init = 2, "adam", "none", True
    a.lr, a.lr_actor, a.batch_size, a.polyak, a.expectile = 1e-4, 1e-4, 1024, 0.01, 0.95
    return cfg


def _psm() -> Config:
    """PSM's hyper-parameters (its released code's defaults); sources in the docstring of fbperl.agents.psm."""
    cfg = Config(agent_name="psm", arch=_reference_fb_arch())  # phi 256 x 2 hidden, psi = the original F
    a = cfg.agent
    a.q_heads, a.optimizer, a.lr_scheduler, a.weight_init = 2, "adam", "none", True
    a.z_dim, a.batch_size, a.lr, a.lr_actor, a.polyak = 128, 1024, 1e-4, 1e-4, 0.01
    return cfg


def _register_all() -> None:
    register_agent("vcfb", _vcfb, "VC-FB: original FB + CQL penalty on Q = F^T z (12 actions, Lagrange gap 50)",
                   f"{JEEN}; thesis 4.1.3")
    register_agent("mcfb", _mcfb, "MC-FB: original FB + CQL penalty on M = F^T B (12 actions, Lagrange gap 50)",
                   f"{JEEN}; thesis 4.1.3")
    register_agent("hilp", _hilp, "HILP: Hilbert representation phi + latent TD3 policy on (phi(s')-phi(s))^T z",
                   "Park, Kreiman & Levine 2024, 'Foundation policies with Hilbert representations' "
                   "(seohongpark/HILP)", agent_class="hilp")
    register_agent("psm", _psm, "PSM: phi from 2^16 fixed proto policies' measures, then a task head psi(s,a,z)^T phi "
                   "and a TD3 actor", PSM, agent_class="psm")
    register_agent("fb+ftransformer", _fb_ftransformer, "ablation: original FB with the transformer F of FB-PERL",
                   "thesis 6.4 'Original FB + F'")
    register_agent("fb+btransformer", _fb_btransformer, "ablation: original FB with the transformer B of FB-PERL",
                   "thesis 6.4 'Original FB + B'")
    register_agent("fb+singleq", _fb_singleq, "ablation: original FB with single Q-learning (one F head)",
                   "thesis 6.4 'Single Q Learning with Original FB'")
    register_agent("fb+singleq+conservative", _fb_singleq_conservative,
                   "ablation: original FB, single Q + the VC-FB penalty",
                   "thesis 6.4 'Single Q Learning + Conservatism'")
    register_agent("fbperl+cql", _fbperl_cql, "FB-PERL-light + the VC-FB (CQL) penalty on Q = F^T z",
                   f"thesis 6.5 'CQL'; {JEEN}")
    register_agent("fbperl+iql", _fbperl_light,
                   "FB-PERL-light + scalar V(s,z) by expectile regression (tau 0.7) on F^T z, Q-loss with V target",
                   "thesis 6.5 'IQL with B regularization'; Kostrikov et al. 2022")
    register_agent("fbperl+sql", _fbperl_light,
                   "FB-PERL-light + scalar V(s,z) by SQL's sparse value objective (alpha 2) on F^T z",
                   f"thesis 6.5 'SQL'; {XU}")
    register_agent("fbperl+eql", _fbperl_light,
                   "FB-PERL-light + scalar V(s,z) by EQL's exponential value objective (alpha 2) on F^T z",
                   f"thesis 6.5 'EQL'; {XU}")


_register_all()
