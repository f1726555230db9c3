"""Errors a user can cause (the CLI maps each to its exit code: `cli.exit_code`).

Bad data and bad configs are also ValueErrors, so that library callers can catch them as such.
Anything else that escapes a command is a bug and shows a traceback.
"""

import signal


class PkmError(Exception):
    """Base of the errors the CLI reports in one line, without a traceback."""


class PkmUserError(PkmError, ValueError):
    """Bad input that is not a config error: a bad artefact, an infeasible trajectory, a divergence."""


class PkmConfigError(PkmError, ValueError):
    """A bad config or bad usage; `messages` holds one located line per problem (`FILE:LINE:COL: ...`)."""

    def __init__(self, messages: list[str] | str):
        self.messages = [messages] if isinstance(messages, str) else list(messages)
        super().__init__("\n".join(self.messages))


class PkmInterrupted(PkmError):
    """The command was stopped by SIGINT (exit 130) or SIGTERM (exit 143)."""

    def __init__(self, signum: int, kept: str = ""):
        self.signum = signum
        self.signal_name = signal.Signals(signum).name
        self.kept = kept  # what the command kept and wrote before it stopped ("" if nothing)
        super().__init__(f"interrupted by {self.signal_name}")
