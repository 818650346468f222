"""Exit codes of the `psotrack` commands and the one way they report a refusal."""

from __future__ import annotations

import sys

EXIT_OK = 0
EXIT_FAILED = 1  # the command ran and something in it failed (a job, the server)
EXIT_USAGE = 2  # bad arguments or input: nothing was done (argparse's code too)


def fail(command: str, message: str) -> int:
    """Print `psotrack COMMAND: error: MESSAGE` to stderr; EXIT_USAGE."""
    print(f"psotrack {command}: error: {message}", file=sys.stderr)
    return EXIT_USAGE
