"""Task definitions per domain; each module exposes ``TASK_BUILDERS: dict[str, builder]``."""
