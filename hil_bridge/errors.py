"""The one exception tree of hil_bridge.

User mistakes (bad files, bad channel strings, missing pieces) are
:class:`ConfigError` and make the ``hil`` command print one line and exit 2.
"""


class HilError(Exception):
    """Base of every error hil_bridge raises on purpose."""

    exit_code = 1


class ConfigError(HilError):
    """A user input is wrong: a file, a field, a channel string, an option."""

    exit_code = 2


class MissingDependencyError(ConfigError):
    """A program or package the command needs is not installed (says how to get it)."""


class BusError(HilError):
    """A CAN bus could not be opened or used."""

    exit_code = 2


class RunError(HilError):
    """A HIL run failed: a node died, missed its deadline, or the plant failed."""

    exit_code = 1


class DeadlineMissError(RunError):
    """A participant did not acknowledge a tick in time."""


class IntegrityError(RunError):
    """A run ended, but something no participant of a clean run does happened
    (foreign lockstep frames, frames dropped, I/O frames for another node) and no
    fault script declared it: its result is not evidence (summary ``integrity``)."""

    exit_code = 5
