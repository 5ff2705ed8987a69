"""``graspdata angles``: convert angle values between named conventions."""

from __future__ import annotations

import click

from .. import angles as A
from .common import echo_json, handle_errors, json_option, verbosity

_NAMES = list(A.CONVENTIONS)


def _conventions_help() -> str:
    return "\n".join(f"  {c.name:<11} {c.description}" for c in A.CONVENTIONS.values())


@click.command(
    context_settings={"ignore_unknown_options": True},
    epilog="\b\nConventions:\n" + _conventions_help(),
)
@click.option("--from", "src", type=click.Choice(_NAMES), help="Convention of the values given.")
@click.option("--to", "dst", type=click.Choice(_NAMES), help="Convention to print them in.")
@click.option("--list", "list_", is_flag=True, help="List the conventions and exit.")
@click.argument("values", nargs=-1, type=float)
@json_option
@handle_errors
def angles(
    src: str | None, dst: str | None, list_: bool, values: tuple[float, ...], as_json: bool
) -> None:
    """Print each VALUE converted from one angle convention to another, one per line.

    The angle describes the same box edge on both sides; conventions that tie the angle to the
    longer edge (le90, le135) or a quarter turn (oc) may swap w and h, which only box-level
    conversion (graspdata.angles.box_to / box_from) can do. Negative values are fine:
    `graspdata angles --from jacquard --to image -45`.
    """
    if list_:
        if as_json:
            echo_json({c.name: c.description for c in A.CONVENTIONS.values()})
        else:
            click.echo(_conventions_help())
        return
    if not src or not dst:
        raise click.UsageError("--from and --to are required (see --list)")
    if not values:
        raise click.UsageError("give at least one VALUE")
    out = A.convert(list(values), src, dst)
    swap = A.needs_swap(out, dst)
    if as_json:
        echo_json(
            {
                "from": src,
                "to": dst,
                "values": [float(v) for v in out],
                "swap_w_h": [bool(b) for b in swap],
            }
        )
        return
    for v in out:
        click.echo(repr(float(v)))
    if swap.any() and verbosity() >= 0:
        click.echo(
            f"note: values outside {dst}'s quarter range describe the other edge of the box "
            "(swap w and h); convert boxes with graspdata.angles.box_to",
            err=True,
        )
