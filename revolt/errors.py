"""Errors that the CLI turns into one-line messages and exit codes."""

from __future__ import annotations


class RevoltError(Exception):
    """A failure the user can act on. ``exit_code`` 2 = usage/config, 1 = runtime."""

    exit_code = 1


class UsageError(RevoltError):
    """Bad input: a config key, an unknown robot id, a missing database."""

    exit_code = 2


class ConfigError(UsageError):
    """A config value is unknown, of the wrong type or out of range.

    ``key`` names the setting (``duration``, later prefixed by the loader to
    ``experiments.battery.simulation.duration``); ``problem`` says what is allowed.
    """

    def __init__(self, key: str, problem: str) -> None:
        super().__init__(f"{key}: {problem}")
        self.key = key
        self.problem = problem

    def under(self, prefix: str) -> ConfigError:
        """The same error with its key placed under a config section."""
        return ConfigError(f"{prefix}.{self.key}", self.problem)


class StoreError(RevoltError):
    """The database cannot be used (corrupt, not revolt's, incompatible)."""

    exit_code = 2
