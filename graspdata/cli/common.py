"""What every command shares: error handling with exit codes, JSON output, report printing."""

from __future__ import annotations

import functools
import json
import sys
from collections.abc import Callable
from typing import Any

import click

from ..errors import DataError, GraspdataError, UsageError

EXIT_OK, EXIT_DATA, EXIT_USAGE = 0, 1, 2


def handle_errors(fn: Callable) -> Callable:
    """Turn graspdata errors into one `error:` line on stderr and the documented exit code:
    1 for data errors, 2 for usage errors. Other exceptions are bugs and keep their traceback."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except UsageError as e:
            click.echo(f"error: {e}", err=True)
            sys.exit(EXIT_USAGE)
        except (DataError, GraspdataError) as e:
            click.echo(f"error: {e}", err=True)
            sys.exit(EXIT_DATA)

    return wrapper


def echo_json(obj: Any) -> None:
    click.echo(json.dumps(obj, indent=2, default=str))


json_option = click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
jobs_option = click.option(
    "-j",
    "--jobs",
    type=click.IntRange(1),
    default=1,
    show_default=True,
    help="Worker processes.",
)
strict_option = click.option(
    "--strict", is_flag=True, help="Fail (exit 1, nothing written) if any record is skipped."
)
