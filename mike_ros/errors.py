"""User-facing errors: one line naming the problem and the fix, no traceback.

Core modules raise :class:`UserError` for bad input (impossible parameters, corrupt bags, ...);
the CLI (``mike_ros.cli``) prints ``mike-ros <command>: error: <message>`` and exits with status 2.
"""

import argparse


class UserError(Exception):
    """Bad input from the user; the message says what is wrong and how to fix it."""

    exit_code = 2


class NotImplementedYet(UserError):
    """A command whose implementation belongs to a later issue."""

    exit_code = 3


def require(condition, message):
    """Raise :class:`UserError` with ``message`` unless ``condition`` holds."""
    if not condition:
        raise UserError(message)


class CliParser(argparse.ArgumentParser):
    """argparse whose errors are UserErrors: one line ``mike-ros <command>: error: ...`` and exit 2 through
    :func:`mike_ros.cli.run_command`, instead of argparse's usage block on stderr."""

    def error(self, message):
        raise UserError(f"{message} (see '{self.prog} --help')")
