"""Errors a user can cause, each with the exit code the CLI returns.

Anything else that escapes a command is a bug and shows a traceback.
"""

import signal


class PkmError(Exception):
    """Base of the errors the CLI reports in one line, without a traceback."""

    exit_code = 1


class PkmUserError(PkmError):
    """Bad input that is not a config error: a bad artefact, an infeasible trajectory, a divergence."""

    exit_code = 1


class PkmConfigError(PkmError):
    """A bad config or bad usage; `messages` holds one located line per problem (`FILE:LINE:COL: ...`)."""

    exit_code = 2

    def __init__(self, messages: list[str] | str):
        self.messages = [messages] if isinstance(messages, str) else list(messages)
        super().__init__("\n".join(self.messages))


class PkmInterrupted(PkmError):
    """The command was stopped by SIGINT (exit 130) or SIGTERM (exit 143)."""

    def __init__(self, signum: int):
        self.signum = signum
        self.signal_name = signal.Signals(signum).name
        self.exit_code = 128 + signum
        super().__init__(f"interrupted by {self.signal_name}")
