"""`fbperl config`: print the resolved config of an agent (on a domain), as `fbperl train` would build it."""

from __future__ import annotations

import argparse


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "config", help="print the resolved config of --agent (with --domain's defaults and key=value)",
        description="Print the config `fbperl train` would resolve: agent preset -> the domain's defaults "
                    "-> --config YAML -> key=value. The output is a valid --config file.")
    parser.add_argument("--agent", required=True, help="agent name (see `fbperl agents`)")
    parser.add_argument("--domain", help="apply this domain's defaults (e.g. point_mass_maze: discount 0.99, z_dim 100)")
    parser.add_argument("--config", help="YAML file of config keys")
    parser.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fbperl.agents import domain_defaults, resolve_config

    cfg = resolve_config(args.agent, args.config, args.overrides, domain=args.domain)
    defaults = domain_defaults(args.domain)
    if defaults:
        print(f"# domain defaults of {args.domain}: " + ", ".join(f"{k}={v}" for k, v in defaults))
    print(cfg.to_yaml(), end="")
    return 0
