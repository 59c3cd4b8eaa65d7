"""Exact-resume state of agents that list their extra modules and optimisers by attribute name."""

from __future__ import annotations


class NamedStateMixin:
    """``state_dict`` / ``load_state_dict`` for an agent with ``model``, ``generator``, ``step`` and the
    attributes named in ``_MODULES`` and ``_OPTIMIZERS`` (an attribute that is None is skipped)."""

    _MODULES: tuple[str, ...] = ()
    _OPTIMIZERS: tuple[str, ...] = ()

    @property
    def acting_model(self):
        """The inference model that is evaluated and saved: the online one."""
        return self.model

    def state_dict(self) -> dict:
        """Everything needed to continue training exactly."""
        state = {"model": self.model.state_dict(), "generator": self.generator.get_state(), "step": self.step}
        for name in self._MODULES + self._OPTIMIZERS:
            if getattr(self, name) is not None:
                state[name] = getattr(self, name).state_dict()
        return state

    def load_state_dict(self, state: dict) -> None:
        self.model.load_state_dict(state["model"])
        for name in self._MODULES + self._OPTIMIZERS:
            if getattr(self, name) is not None:
                getattr(self, name).load_state_dict(state[name])
        self.generator.set_state(state["generator"])
        self.step = state["step"]
