"""A stop signal whose ``Interrupted`` Python swallowed (raised inside ``__del__``) still stops the command."""

from __future__ import annotations

import gc
import signal

import numpy as np
import pytest

from fbperl.data.writer import DatasetWriter, partial_path
from fbperl.errors import Interrupted
from fbperl.interrupts import interrupt_on_signals, raise_if_interrupted

pytestmark = pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")


class _SignalInDel:
    """Receives SIGTERM during its finaliser, where Python prints and drops any exception."""

    def __del__(self):
        signal.raise_signal(signal.SIGTERM)


def _swallow_a_sigterm() -> None:
    obj = _SignalInDel()
    del obj
    gc.collect()


def test_a_swallowed_signal_is_raised_again_on_the_blocks_exit():
    went_on = False
    with pytest.raises(Interrupted) as info, interrupt_on_signals():
        _swallow_a_sigterm()
        went_on = True  # Python did drop the first raise
    assert went_on and info.value.signum == signal.SIGTERM


def test_the_remembered_signal_is_forgotten_after_the_block():
    with pytest.raises(Interrupted), interrupt_on_signals():
        _swallow_a_sigterm()
    raise_if_interrupted()  # nothing pending any more
    with interrupt_on_signals():
        pass


def _episode(length: int = 5):
    rng = np.random.default_rng(0)
    return (rng.normal(size=(length + 1, 4)), rng.uniform(-1, 1, size=(length, 2)), rng.normal(size=(length, 4)))


@pytest.mark.parametrize("then_add", [False, True], ids=["then_publish", "then_add_an_episode"])
def test_a_writer_neither_publishes_nor_adds_after_a_swallowed_signal(tmp_path, then_add):
    out = tmp_path / "ds"
    with pytest.raises(Interrupted), interrupt_on_signals():
        with DatasetWriter(out, domain="point_mass_maze", collector="test") as writer:
            writer.add_episode(*_episode())
            _swallow_a_sigterm()
            if then_add:
                writer.add_episode(*_episode())
                pytest.fail("add_episode went on after the signal")
    assert not out.exists() and not partial_path(out).exists()
