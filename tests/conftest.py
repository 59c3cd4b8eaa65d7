"""Fixtures shared by every test folder."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def forget_reward_functions():
    """Reward-function tasks registered by a test (``register_reward``, datasets that record them) are
    dropped after it, so no test sees another's tasks."""
    from fbperl.envs import reward_functions

    before = {domain: dict(tasks) for domain, tasks in reward_functions._FUNCTION_TASKS.items()}
    yield
    reward_functions._FUNCTION_TASKS.clear()
    reward_functions._FUNCTION_TASKS.update(before)
