"""Placeholder for commands whose implementation belongs to a later issue: it says so and fails."""

import argparse

from mike_ros.errors import NotImplementedYet


def pending(issue, what):
    """Return a ``main(argv, prog)`` that parses ``--help`` and otherwise exits 'not implemented yet'."""

    def main(argv, prog="mike-ros"):
        parser = argparse.ArgumentParser(prog=prog, description=f"{what} (not implemented yet: issue #{issue})")
        parser.parse_known_args(argv)
        raise NotImplementedYet(f"not implemented yet: {what} arrives with issue #{issue}")

    return main
