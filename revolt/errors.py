"""Errors that the CLI turns into one-line messages and exit codes.

Exit codes: 0 success, 1 runtime failure (:class:`RevoltError`), 2 usage, configuration or
unusable database (:class:`UsageError`, :class:`StoreError`), 130 Ctrl-C
(``KeyboardInterrupt``), 143 SIGTERM (:class:`Terminated`), 129 SIGHUP (:class:`HungUp`).
"""

from __future__ import annotations


class RevoltError(Exception):
    """A failure the user can act on. ``exit_code`` 2 = usage/config, 1 = runtime."""

    exit_code = 1


class EngineUnavailable(RevoltError):
    """A physics engine cannot start here: its library is missing, or the environment
    chooses something it cannot do (``MUJOCO_GL``). Not a robot's failure: a run stops."""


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


class WaitTimeout(RevoltError):
    """A bounded wait ran out: ``what`` did not happen within ``seconds``.

    ``setting`` names what sets the bound (``timeout`` of :func:`revolt.store.open_store`);
    :meth:`under` gives the same error naming another one, e.g. a command-line flag.
    """

    def __init__(self, what: str, seconds: float, setting: str) -> None:
        super().__init__(f"{what} within {seconds:g} s ({setting})")
        self.what = what
        self.seconds = seconds
        self.setting = setting

    def under(self, setting: str) -> WaitTimeout:
        """The same error, naming ``setting`` as what sets the bound."""
        return WaitTimeout(self.what, self.seconds, setting)


class RunBusy(UsageError):
    """Another driver holds the lease of the run this one was asked to work on."""


class LeaseLost(RevoltError):
    """This driver's lease was taken over (it looked dead); it must stop writing the run."""


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Ctrl-C would be, so that it stops a command the same way.

    It is a ``KeyboardInterrupt`` so that every clean-up written for Ctrl-C (workers
    stopped, the run marked ``interrupted``, half-written files removed) runs for it too.
    """

    exit_code = 143


class HungUp(Terminated):
    """SIGHUP (the terminal or SSH session closed), which stops a command like SIGTERM."""

    exit_code = 129
