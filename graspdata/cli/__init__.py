"""The ``graspdata`` command line. Command modules are imported only when their command runs,
so ``graspdata convert --help`` never imports torch or albumentations."""

from __future__ import annotations

import importlib

import click

from .common import add_output_options

# name -> (module:attribute, one-line help shown by `graspdata --help`)
COMMANDS: dict[str, tuple[str, str]] = {
    "convert": ("graspdata.cli.convert:convert", "Convert a dataset between formats."),
    "detect": ("graspdata.cli.convert:detect", "Print the format of a dataset folder or file."),
    "angles": ("graspdata.cli.angles:angles", "Convert angle values between conventions."),
    "score": ("graspdata.cli.score:score", "Score predictions with the rectangle metric."),
    "augment": ("graspdata.cli.augment:augment", "Augment images together with their grasps."),
    "stats": ("graspdata.cli.qa:stats", "Summarise a dataset: counts, sizes, angles."),
    "validate": ("graspdata.cli.qa:validate", "List every problem in a dataset, with its file."),
    "draw": ("graspdata.cli.draw:draw", "Draw grasps (and predictions) on the images."),
    "synth": ("graspdata.cli.synth:synth", "Make a synthetic dataset with known grasps."),
    "cornell": ("graspdata.cli.cornell:cornell", "Cornell helpers (depth from point clouds)."),
    "train": ("graspdata.cli.train:train", "Train the reference G-RCenterNet detector."),
    "predict": ("graspdata.cli.predict:predict", "Predict grasps with a trained checkpoint."),
    "export": ("graspdata.cli.export:export", "Export a trained checkpoint to ONNX."),
    "report": ("graspdata.cli.report:report", "Write one self-contained HTML report page."),
}


class LazyGroup(click.Group):
    """A group whose commands live in COMMANDS and are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        module, attr = COMMANDS[name][0].split(":")
        return add_output_options(getattr(importlib.import_module(module), attr))

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = [(name, COMMANDS[name][1]) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="graspdata")
def main() -> None:
    """graspdata: planar robotic-grasp datasets (Cornell, Jacquard, LabelImg2, roLabelImg, CVAT,
    GraspNet, YOLO-OBB, DOTA, CSV): convert, augment, score, draw, report, train.

    Every grasp is (x, y, w, h, θ): centre in pixels, w the gripper opening, h the jaw size,
    θ in [0, π) radians, clockwise on screen. Run `graspdata COMMAND --help` for details.
    """


add_output_options(main)  # -q / -v / --progress before the command name too
