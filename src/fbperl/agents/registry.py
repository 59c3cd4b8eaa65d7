"""The agent registry: every ``--agent`` name, its preset (a Config) and the class that trains it."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from fbperl.config import Config, NetworkConfig, apply_net_preset
from fbperl.registry import Registry


@dataclass(frozen=True)
class AgentEntry:
    make_config: Callable[[], Config]
    agent_class: str  # "fb", "hilp" or "psm": resolved lazily so importing the registry stays cheap
    source: str


AGENTS: Registry[AgentEntry] = Registry("agent")


def _reference_fb_arch() -> NetworkConfig:
    """Table 5.2 "Reference" column, read with the text of thesis 5.1.1 (original FB, Touati et al.)."""
    return NetworkConfig(f_arch="mlp", b_arch="mlp", preprocessor_hidden_dim=1024, preprocessor_feature_dim=512,
                         f_hidden_dim=1024, f_layers=1, b_hidden_dim=256, b_layers=2, actor_hidden_dim=1024)


def _fb() -> Config:
    cfg = Config(agent_name="fb", arch=_reference_fb_arch())
    a = cfg.agent
    a.q_heads, a.optimizer, a.lr_scheduler, a.weight_init = 2, "adam", "none", False
    return cfg


def _fbperl_light() -> Config:
    return Config(agent_name="fbperl-light")  # every default is the "Ours" column


def _fbperl_reg() -> Config:
    cfg = Config(agent_name="fbperl-reg")
    cfg.agent.o_network, cfg.agent.b_reg_coef = True, 1.0
    return cfg


def register_agent(name: str, make_config: Callable[[], Config], help: str, source: str, agent_class: str = "fb") -> None:
    def named() -> Config:
        cfg = make_config()
        cfg.agent_name = name
        return cfg

    AGENTS.register(name, AgentEntry(named, agent_class, source), help)


register_agent("fb", _fb, "original FB: MLP F (two heads, double-Q min) and B, Adam",
               "Touati & Ollivier 2021; Touati et al. 2023; thesis Table 5.2 'Reference'")
register_agent("fbperl-light", _fbperl_light,
               "FB-PERL-light (Alg. 5.1): transformer F/B, single Q, AdamW + cosine restarts",
               "thesis Alg. 5.1, Table 5.2 'Ours'")
register_agent("fbperl-reg", _fbperl_reg,
               "FB-PERL-regularized (Alg. 5.2): + in-sample O network (expectile 0.7) and B regulariser",
               "thesis Alg. 5.2, section 4.2")


def agent_preset(name: str) -> Config:
    """A fresh Config holding the agent's preset at the thesis size."""
    _load_extra_agents()
    return AGENTS.get(name).make_config()


def make_agent(cfg: Config, obs_dim: int, action_dim: int, discrete: bool = False, device: str = "cpu",
               domain: str | None = None, obs_stats: tuple | None = None):
    """Build the training agent named by ``cfg.agent_name``.

    ``domain`` resolves ``b_input=goal``; ``obs_stats`` = (mean, std) of the training observations
    for ``obs_norm`` (the statistics are part of the model).
    """
    _load_extra_agents()
    kind = AGENTS.get(cfg.agent_name).agent_class
    if kind == "psm":
        from fbperl.agents.psm import PSMAgent

        return PSMAgent(cfg, obs_dim, action_dim, discrete=discrete, device=device, domain=domain,
                        obs_stats=obs_stats)
    if kind == "hilp":
        from fbperl.agents.hilp import HILPAgent
        from fbperl.errors import ConfigError

        if cfg.arch.obs_norm or cfg.arch.b_input != "observation":
            raise ConfigError("obs_norm and b_input=goal are options of the FB-family agents, not of hilp")
        return HILPAgent(cfg, obs_dim, action_dim, discrete=discrete, device=device)
    from fbperl.agents.fb import FBAgent

    return FBAgent(cfg, obs_dim, action_dim, discrete=discrete, device=device, domain=domain, obs_stats=obs_stats)


def agent_names() -> list[str]:
    _load_extra_agents()
    return AGENTS.names()


def _load_extra_agents() -> None:
    """Baselines and ablations register themselves in their own module (issue 7)."""
    import importlib.util

    if importlib.util.find_spec("fbperl.agents.variants") is not None:
        import fbperl.agents.variants  # noqa: F401


def config_for(name: str, net: str = "thesis") -> Config:
    cfg = agent_preset(name)
    apply_net_preset(cfg, net)
    return cfg
