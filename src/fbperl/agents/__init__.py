"""Training agents. ``make_agent(cfg, obs_dim, action_dim)`` builds the one ``cfg.agent_name`` names."""

from fbperl.agents.registry import AGENTS, agent_names, agent_preset, config_for, make_agent

__all__ = ["AGENTS", "agent_names", "agent_preset", "config_for", "make_agent"]
