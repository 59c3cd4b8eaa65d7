"""Display order of agents, domains, tasks and datasets: the thesis's order first, then alphabetical."""

from __future__ import annotations

from collections.abc import Iterable

from fbperl.report.reference import AGENT_ORDER, DATASET_ORDER, DOMAIN_ORDER, TASK_ORDER


def _rank(order: list[str], name: str) -> tuple[int, str]:
    return (order.index(name) if name in order else len(order), name)


def arm_sort_key(arm: tuple[str, str]) -> tuple:
    agent, net = arm
    return (*_rank(AGENT_ORDER, agent), net != "thesis", net)


def ordered_arms(arms: Iterable[tuple[str, str]]) -> list[tuple[str, str]]:
    return sorted(set(arms), key=arm_sort_key)


def ordered_domains(domains: Iterable[str]) -> list[str]:
    return sorted(set(domains), key=lambda d: _rank(DOMAIN_ORDER, d))


def ordered_tasks(domain: str, tasks: Iterable[str]) -> list[str]:
    return sorted(set(tasks), key=lambda t: _rank(TASK_ORDER.get(domain, []), t))


def ordered_datasets(datasets: Iterable[str]) -> list[str]:
    return sorted(set(datasets), key=lambda d: _rank(DATASET_ORDER, d))
