"""fbperl: zero-shot reinforcement learning with forward-backward representations."""

__version__ = "0.1.0"
