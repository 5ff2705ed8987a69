"""``graspdata export``: a trained checkpoint as an ONNX model (docs/train.md)."""

from __future__ import annotations

from pathlib import Path

import click

from ..errors import UsageError
from .common import echo_json, handle_errors, json_option, printable


@click.command()
@click.argument("checkpoint", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--onnx",
    "onnx_out",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="ONNX file to write; the preprocessing is stated in its metadata.",
)
@click.option("--opset", type=click.IntRange(13), default=17, show_default=True, help="ONNX opset.")
@click.option("--overwrite", is_flag=True, help="Replace an existing output file.")
@json_option
@handle_errors
def export(checkpoint: Path, onnx_out: Path, opset: int, overwrite: bool, as_json: bool) -> None:
    """Export CHECKPOINT (a graspdata train run's best.pt or last.pt) to ONNX.

    Input "input" (N, C, S, S), letterboxed and normalised; outputs the raw head maps hm
    (logits), off, size, angle at stride 4. The metadata (graspdata.*) states the input size,
    channels, mean/std, letterbox rule and decoding.
    """
    from ..outputs import check_not_input

    check_not_input(onnx_out, checkpoint)
    if onnx_out.exists() and not overwrite:
        raise UsageError(f"output {onnx_out} exists (use --overwrite to replace it)")
    from ..train.export import export_onnx

    meta = export_onnx(checkpoint, onnx_out, opset)
    size = meta["graspdata.input_size"]
    click.echo(
        printable(
            f"wrote {onnx_out}: {meta['graspdata.channels']} input {size}×{size}, opset {opset}"
        ),
        err=True,
    )
    if as_json:
        echo_json({"out": str(onnx_out), "metadata": meta})
