"""`revolt replay`: re-simulate a stored robot, check its measures, export what it does."""

from __future__ import annotations

import json
import re
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import click
from rich.console import Console
from rich.table import Table

from revolt.body import drawing_format, save_body, to_urdf
from revolt.cli.options import (
    db_option,
    dpi_option,
    force_option,
    json_option,
    open_db,
    outputs_for,
)
from revolt.cli.parsing import flags_for, parse_size, require_display
from revolt.errors import RevoltError, UsageError
from revolt.replay import (
    HOLDING_SPEED,
    VIDEO_FORMATS,
    EnergySplit,
    PreparedReplay,
    ReplayRecorder,
    ReplayResult,
    TrajectoryRecorder,
    VideoRecorder,
    flat_measures,
    prepare,
    robot_extent,
    same_value,
    split_run,
)
from revolt.sim.engine import viewer
from revolt.sim.tasks import TaskSettings
from revolt.store import BEST_BY

#: The settings these options set, for error messages that name the option.
_FLAGS = {"duration": "--duration", "by": "--by", "fps": "--fps", "experiment": "--experiment"}
_SPEED = click.FloatRange(min=0.0, min_open=True, max=1e3)

_PATH = click.Path(dir_okay=False, path_type=Path)
# What a stored robot id looks like (robot_id(): NAME-rR-gG-iI).
_ROBOT_ID = re.compile(r".*-r\d+-g\d+-i\d+$")


class _ReplayCommand(click.Command):
    """Says how to pass a robot id that starts with '-' (Click reads it as an option)."""

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        given = list(args)  # the parser consumes the list it is given
        try:
            return super().parse_args(ctx, args)
        except click.NoSuchOption as exc:
            ids = [arg for arg in given if arg.startswith("-") and _ROBOT_ID.match(arg)]
            if not ids:
                raise
            hint = f"a robot id that starts with '-' goes after '--': revolt replay -- {ids[0]}"
            raise click.UsageError(
                f"{exc.format_message().rstrip('.')}; {hint}", ctx=exc.ctx
            ) from None


@click.command(cls=_ReplayCommand)
@click.argument("robot_id", required=False)
@db_option
@click.option("--best", is_flag=True, help="Replay the top robot of the last generation.")
@click.option("--experiment", help="With --best: the experiment (needed if several are stored).")
@click.option(
    "--by",
    type=click.Choice(BEST_BY),
    default=None,
    help="With --best: rank by speed (ties: charge) or by charge (ties: speed). [default: speed]",
)
@json_option
@click.option("--urdf", "urdf_path", type=_PATH, help="Write the robot's URDF here.")
@click.option(
    "--png",
    "--image",
    "png_path",
    type=_PATH,
    help="Write its top-down drawing, titled and with a key: png, or svg or pdf by suffix.",
)
@dpi_option
@click.option("--trajectory", "trajectory_path", type=_PATH, help="Write a CSV per control step.")
@click.option("--video", "video_path", type=_PATH, help="Render the run to an .mp4 or .gif.")
@click.option("--fps", type=float, default=10.0, show_default=True, help="Video frames per s.")
@click.option("--size", default="320x240", show_default=True, help="Video size, WIDTHxHEIGHT.")
@click.option("--gui", is_flag=True, help="Watch the run in PyBullet's window (needs a display).")
@click.option("--duration", type=float, help="Simulated seconds instead of the stored ones.")
@click.option(
    "--energy-split",
    is_flag=True,
    help="Also split what the servos would draw under the electrical model into idle, "
    "holding and moving (any stored measure).",
)
@click.option(
    "--holding-speed",
    type=_SPEED,
    default=HOLDING_SPEED,
    show_default=True,
    help="With --energy-split: a servo slower than this (rad/s) holds its joint.",
)
@force_option
def replay(
    robot_id: str | None,
    db: str,
    db_timeout: int,
    best: bool,
    experiment: str | None,
    by: str | None,
    as_json: bool,
    urdf_path: Path | None,
    png_path: Path | None,
    trajectory_path: Path | None,
    video_path: Path | None,
    fps: float,
    size: str,
    gui: bool,
    duration: float | None,
    energy_split: bool,
    holding_speed: float,
    force: bool,
    dpi: int,
) -> None:
    """Re-simulate a stored robot and check that it reproduces its stored measures.

    Stored and replayed measures must be identical to the last bit; if they are not, the
    command says which differ and exits with status 1. With --duration the run is longer
    or shorter than the stored one, so nothing is compared.

    The trajectory CSV has one row per control step: time, core x, y, z (m), roll, pitch,
    yaw (rad), one angle per joint (rad), power (mean W over the interval ending at that
    row) and charge (J left).

    --energy-split divides what the servos would draw from the battery under the
    electrical model (power = "electrical": idle currents, copper losses, no
    regeneration) over the replayed run into idle (the controller and each servo's idle
    current), holding (a servo slower than --holding-speed: torque at (nearly) zero
    speed) and moving. It is a diagnostic, for a run charged by any measure: the run,
    and when its battery ran dry, stay the stored measure's own.

    Files are never written over the database; each appears complete once the replay
    is done, and an existing file of another kind is replaced only with --force. A robot
    id that starts with '-' goes after '--'.

    \b
    Example: revolt replay battery-r0-g2-i1 --video run.mp4 --trajectory run.csv
    Example: revolt replay --best --experiment battery --by charge --json
    Example: revolt replay battery-r0-g2-i1 --energy-split
    """
    _check_choice(robot_id, best, experiment, by)
    if holding_speed != HOLDING_SPEED and not energy_split:
        raise UsageError("--holding-speed sets the split's threshold; add --energy-split")
    if gui:
        require_display()
    frame_size = parse_size(size)
    outputs = outputs_for(db, force)
    targets = _targets(urdf_path, png_path, trajectory_path, video_path)
    for path, kind in targets.values():
        outputs.check(path, kind)  # before anything is simulated
    with flags_for(_FLAGS):
        with open_db(db, db_timeout) as store:
            if best:
                robot_id = store.best_robot(experiment, by or "speed")
            assert robot_id is not None  # _check_choice made sure of it
            record = store.robot(robot_id)
        prepared = prepare(record, duration)
        with ExitStack() as files_in_progress:
            temporary = {
                what: files_in_progress.enter_context(outputs.replacing(path, kind))
                for what, (path, kind) in targets.items()
            }
            trajectory, recorders = _recorders(prepared, temporary, fps, frame_size)
            _write_files(prepared, temporary, dpi)
            if gui:
                recorders.append(_viewer(prepared))
            split = None
            if energy_split:
                result, split = split_run(prepared, holding_speed, recorders)
            else:
                result = prepared.run(recorders)
            if trajectory is not None:
                trajectory.write_csv(temporary["trajectory"])
    # Each file is in place now (renamed over its target as the block ended).
    files = {what: str(path) for what, (path, _) in targets.items()}
    _report(result, files, as_json, split, prepared.job.settings.power)
    if result.matched is False:
        changed = f" (recorded on another platform: {'; '.join(result.platform)})"
        raise RevoltError(
            f"replay of {result.robot_id} differs from the stored measures in: "
            + ", ".join(result.differences)
            + (changed if result.platform else "")
        )


def _viewer(prepared: PreparedReplay) -> ReplayRecorder:
    """A window mirroring the run: its engine's viewer, or another engine's (a viewer is
    fed the core pose and joint angles, so it mirrors a run of any engine)."""
    opener = viewer(prepared.job.settings.engine)
    if opener is None:
        raise UsageError("--gui: no installed engine has a viewer")
    job = prepared.job
    # Only a task other than the paper's is passed, so a viewer that knows none still opens.
    extra = {} if job.task == TaskSettings() else {"task": job.task}
    recorder: ReplayRecorder = opener(job.urdf, job.settings, **extra)
    return recorder


def _targets(
    urdf: Path | None, png: Path | None, trajectory: Path | None, video: Path | None
) -> dict[str, tuple[Path, str]]:
    """``{what: (path, kind)}`` for every file the options ask for, in report order."""
    targets: dict[str, tuple[Path, str]] = {}
    if urdf is not None:
        targets["urdf"] = (urdf, "urdf")
    if png is not None:
        targets["png"] = (png, drawing_format(png))
    if trajectory is not None:
        targets["trajectory"] = (trajectory, "csv")
    if video is not None:
        suffix = video.suffix.lower()
        if suffix not in VIDEO_FORMATS:
            raise UsageError(f"video {video} must end in {' or '.join(VIDEO_FORMATS)}")
        targets["video"] = (video, suffix.lstrip("."))
    return targets


def _check_choice(robot_id: str | None, best: bool, experiment: str | None, by: str | None) -> None:
    if best and robot_id is not None:
        raise UsageError("give either ROBOT_ID or --best, not both")
    if not best and robot_id is None:
        raise UsageError("give a ROBOT_ID to replay, or --best")
    if not best and (experiment is not None or by is not None):
        raise UsageError("--experiment and --by choose the robot for --best; add --best")


def _write_files(prepared: PreparedReplay, temporary: dict[str, Path], dpi: int) -> None:
    robot, name = prepared.robot, prepared.record.row.id
    if "urdf" in temporary:
        temporary["urdf"].write_text(to_urdf(robot, name=name), encoding="utf-8")
    if "png" in temporary:
        # The temporary name keeps the target's suffix, so the suffix gives the format.
        image = temporary["png"]
        save_body(robot.body, image, title=name, fmt=drawing_format(image), dpi=dpi)


def _recorders(
    prepared: PreparedReplay,
    temporary: dict[str, Path],
    fps: float,
    size: tuple[int, int],
) -> tuple[TrajectoryRecorder | None, list[ReplayRecorder]]:
    """The recorders the options ask for, writing to the temporary files."""
    settings = prepared.job.settings
    recorders: list[ReplayRecorder] = []
    trajectory = None
    if "trajectory" in temporary:
        trajectory = TrajectoryRecorder(settings.capacity)
        recorders.append(trajectory)
    if "video" in temporary:
        extent = robot_extent(prepared.robot.body)
        video = VideoRecorder(temporary["video"], settings.capacity, fps, size, extent=extent)
        recorders.append(video)
    return trajectory, recorders


def _report(
    result: ReplayResult,
    files: dict[str, str],
    as_json: bool,
    split: EnergySplit | None,
    power: str,
) -> None:
    if as_json:
        extra = {} if split is None else {"energy_split": {**split.to_dict(), "power": power}}
        click.echo(json.dumps({**result.to_dict(), "files": files, **extra}, sort_keys=True))
        return
    console = Console(highlight=False)
    console.print(_table(result))
    console.print(_verdict(result))
    if split is not None:
        console.print(_split_table(split))
        console.print(_split_note(split, power))
    for kind, path in files.items():
        console.print(f"{kind}: {path}")


def _table(result: ReplayResult) -> Table:
    title = f"Replay of {result.robot_id} ({result.experiment}, repetition {result.repetition})"
    table = Table(title=title)
    table.add_column("measure")
    table.add_column("stored", justify="right")
    table.add_column("replayed", justify="right")
    table.add_column("same", justify="center")
    stored, replayed = flat_measures(result.stored), flat_measures(result.replayed)
    for key in dict.fromkeys([*stored, *replayed]):
        old, new = stored.get(key, "-"), replayed.get(key, "-")
        same = "-" if not result.checked else ("yes" if same_value(old, new) else "NO")
        table.add_row(key, _show(old), _show(new), same)
    if result.checked:
        names = result.descriptors
        wrong = [d for d in result.differences if d.startswith("descriptors.")]
        table.add_row(f"descriptors ({len(names)})", "", "", "NO" if wrong else "yes")
    return table


def _split_table(split: EnergySplit) -> Table:
    table = Table(title="Electrical energy split (a diagnostic)")
    table.add_column("part")
    table.add_column("J", justify="right")
    table.add_column("share", justify="right")
    shares = split.shares()
    parts = {
        "idle": split.idle,
        f"holding (< {split.threshold:g} rad/s)": split.holding,
        "moving": split.moving,
    }
    for (name, joules), share in zip(parts.items(), shares.values(), strict=True):
        table.add_row(name, f"{joules:.4g}", f"{share:.1%}")
    table.add_row("total", f"{split.total:.4g}", "100.0%" if split.total > 0.0 else "-")
    return table


def _split_note(split: EnergySplit, power: str) -> str:
    """What the split is, and how it relates to the experiment's own measure."""
    what = (
        "What the servos would draw under the electrical model over this run, "
        "whatever measure charged it"
    )
    if power == "electrical":
        return f"{what}: here the measure itself; the total is the energy it demanded."
    return f"{what} (here power = {power!r}: the run and its lifetime are that measure's)."


def _show(value: Any) -> str:
    # repr keeps every digit, so a reader can see that the floats are identical.
    return repr(value) if isinstance(value, float) else str(value)


def _verdict(result: ReplayResult) -> str:
    if not result.checked:
        return (
            f"Duration overridden ({result.duration:g} s instead of the stored "
            f"{result.stored_duration:g} s): measures not compared."
        )
    if result.matched:
        return "Replay matches the stored measures exactly."
    return "Replay DIFFERS from the stored measures."
