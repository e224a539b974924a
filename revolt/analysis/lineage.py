"""Where a robot came from: its ancestry back to the initial population, and what changed.

Every stored robot keeps the ids of its parents: one when it is a copy of a tournament
winner (mutated or not), two when it is a crossover (the same id twice when the
tournament drew one robot both times). The store does not say whether a mutation was
applied, but the genotypes do: a crossover child takes each of its rules whole from one
parent, so a rule that matches neither parent's was mutated, and a one-parent child whose
genotype differs from its parent's was mutated. Whether the *body* changed is decided on
the developed bodies (the same development as the evaluation), not on the genotypes, since
many genotype changes never reach the body.

All of this is a pure function of :class:`AnalysisData`: the robot frame gives parents,
measures and descriptors, the genotype lookup the few genotypes that are compared.
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import pandas as pd
from matplotlib.figure import Figure
from matplotlib.patches import ConnectionPatch, Rectangle

from revolt.analysis.data import (
    AnalysisData,
    best_final_robot,
    experiment_config,
    require_robots,
)
from revolt.analysis.style import LINE_COLOUR, line_key
from revolt.body import Robot, add_key
from revolt.config import ExperimentConfig
from revolt.errors import UsageError
from revolt.genotype import Genotype
from revolt.store.cells import decode_genotype

#: Descriptors whose change the table spells out (stored integers, so a change is exact).
COUNTED = ("size", "joints", "bricks")
LINE_COLUMNS = (
    "generation",
    "robot_id",
    "parents",
    "operator",
    "mutated_rules",
    "inherited",
    "body",
    "kept_from",
    "body_change",
    "brain",
    "speed",
    "remaining_charge",
)
#: The line's columns that the figure's CSV adds to each ancestor on the line: how it was
#: born, not who it is or how it did.
BIRTH_COLUMNS = LINE_COLUMNS[LINE_COLUMNS.index("operator") : LINE_COLUMNS.index("speed")]


@dataclass(frozen=True)
class Birth:
    """What the genotypes tell about how one robot was made from its parents."""

    operator: str  # copy | mutation | crossover | crossover + mutation
    mutated_rules: tuple[str, ...]
    # For each distinct parent, the rules the child shares with it.
    inherited: Mapping[str, tuple[str, ...]]


def parent_ids(value: object) -> tuple[str, ...]:
    """The stored parents (``;``-joined in the robot frame) as a tuple, in stored order."""
    if not isinstance(value, str) or not value:
        return ()
    return tuple(value.split(";"))


def ancestry(robots: pd.DataFrame, robot_id: str) -> pd.DataFrame:
    """Every ancestor of ``robot_id`` (and the robot), nearest first.

    ``depth`` is the fewest births between the ancestor and the robot (0 for the robot);
    rows keep the robot frame's columns. A parent id missing from the frame is a
    UsageError: the lineage would silently stop short otherwise.
    """
    indexed = robots.drop_duplicates("robot_id").set_index("robot_id", drop=False)
    if robot_id not in indexed.index:
        raise UsageError(f"no evaluated robot {robot_id} in the analysed experiments")
    depth = {robot_id: 0}
    queue = deque([robot_id])
    while queue:
        current = queue.popleft()
        for parent in dict.fromkeys(parent_ids(indexed.at[current, "parents"])):
            if parent not in indexed.index:
                raise UsageError(f"robot {current} names parent {parent}, which is not stored")
            if parent not in depth:
                depth[parent] = depth[current] + 1
                queue.append(parent)
    rows = indexed.loc[list(depth)].reset_index(drop=True)
    rows["depth"] = list(depth.values())
    return rows


def describe_birth(child: Genotype, parents: Sequence[tuple[str, Genotype]]) -> Birth:
    """Which operator made ``child`` from ``parents`` (id and genotype, in stored order).

    Two stored parents mean crossover ran (also when both are the same robot); a rule
    found in no parent was mutated afterwards. A mutation that left the genotype as it
    was (an add past the length cap) cannot be seen and counts as a copy.
    """
    distinct = dict(parents)
    inherited = {
        pid: tuple(name for name, rule in child.rules.items() if genotype.rules[name] == rule)
        for pid, genotype in distinct.items()
    }
    shared = {name for names in inherited.values() for name in names}
    mutated = tuple(name for name in child.rules if name not in shared)
    crossed = len(parents) == 2
    if crossed:
        operator = "crossover + mutation" if mutated else "crossover"
    else:
        operator = "mutation" if mutated else "copy"
    return Birth(operator, mutated, inherited)


def line_parent(birth: Birth, parents: Sequence[str]) -> str:
    """The parent the child shares most rules with (the first parent on a tie)."""
    order = list(dict.fromkeys(parents))
    return max(order, key=lambda pid: (len(birth.inherited.get(pid, ())), -order.index(pid)))


@dataclass(frozen=True)
class Lineage:
    """One robot's ancestry and its line of descent.

    ``ancestors`` has a row per robot of the ancestry (the robot included) with ``depth``
    and ``on_line``; ``line`` has a row per birth along the line of descent, from the
    robot back to the initial population (columns :data:`LINE_COLUMNS`).
    """

    experiment: str
    repetition: int
    robot_id: str
    ancestors: pd.DataFrame
    line: pd.DataFrame


def lineage(data: AnalysisData, robot_id: str) -> Lineage:
    """The ancestry of ``robot_id`` and the births along its line of descent.

    The line follows, from each child, the parent it shares most rules with, so it runs
    through the robots the final one inherited most from, one per birth, down to
    generation 0. Bodies are developed with the experiment's stored settings.
    """
    from revolt.analysis.bodies import rebuild  # needs the body model; imported late

    robots = require_robots(data, "the lineage")
    rows = ancestry(robots, robot_id)
    experiment = str(rows["experiment"].iloc[0])
    config = experiment_config(data, experiment)
    by_id = rows.set_index("robot_id", drop=False)
    walk, genotypes = _line_of_descent(by_id, robot_id, data)
    robots_built = {pid: rebuild(text, config) for pid, text in genotypes.items()}
    line = pd.DataFrame(
        [_line_row(by_id, step, robots_built) for step in walk],
        columns=list(LINE_COLUMNS),
    )
    rows["on_line"] = rows["robot_id"].isin(line["robot_id"])
    return Lineage(experiment, int(rows["repetition"].iloc[0]), robot_id, rows, line)


Step = tuple[str, tuple[str, ...], Birth]


def _line_of_descent(
    by_id: pd.DataFrame, robot_id: str, data: AnalysisData
) -> tuple[list[Step], dict[str, str]]:
    """(child, parents, birth) from the robot down to generation 0, and the genotypes read."""
    steps: list[Step] = []
    genotypes: dict[str, str] = {}
    current = robot_id
    while True:
        parents = parent_ids(by_id.at[current, "parents"])
        wanted = [r for r in (current, *dict.fromkeys(parents)) if r not in genotypes]
        genotypes.update(data.genotypes(wanted))
        if not parents:
            steps.append((current, (), Birth("initial", (), {})))
            return steps, genotypes
        child = decode_genotype(genotypes[current], current)
        birth = describe_birth(child, [(p, decode_genotype(genotypes[p], p)) for p in parents])
        steps.append((current, parents, birth))
        current = line_parent(birth, parents)


def _line_row(by_id: pd.DataFrame, step: Step, built: Mapping[str, Robot]) -> list[object]:
    child, parents, birth = step
    body, kept_from, brain, change = "initial", "", "initial", ""
    if parents:
        distinct = list(dict.fromkeys(parents))
        kept = [p for p in distinct if built[p].body == built[child].body]
        body, kept_from = ("kept", kept[0]) if kept else ("new", "")
        same_brain = any(built[p].brain == built[child].brain for p in distinct)
        brain = "kept" if same_brain else "new"
        change = _counted_change(by_id, line_parent(birth, parents), child)
    inherited = "; ".join(
        f"{' '.join(names) or 'none'} from {pid}" for pid, names in birth.inherited.items()
    )
    return [
        int(_cell(by_id, child, "born")),
        child,
        ";".join(parents),
        birth.operator,
        " ".join(birth.mutated_rules),
        inherited,
        body,
        kept_from,
        change,
        brain,
        float(_cell(by_id, child, "speed")),
        float(_cell(by_id, child, "remaining_charge")),
    ]


def made_by(row: pd.Series) -> str:
    """``crossover of g0-i2 and g0-i3, mutation of AJ1``: one birth of the line, in words."""
    parents = [short_id(p) for p in dict.fromkeys(parent_ids(row["parents"]))]
    operator = str(row["operator"])
    if operator == "initial":
        return "initial population"
    if operator.startswith("crossover"):
        text = f"crossover of {' and '.join(parents)}"
        if len(parents) == 1:
            text += " with itself"
    else:
        text = f"{'mutation' if operator == 'mutation' else 'copy'} of {parents[0]}"
    if row["mutated_rules"] and operator.startswith("crossover"):
        text += f", mutation of {row['mutated_rules']}"
    elif row["mutated_rules"]:
        text += f" in {row['mutated_rules']}"
    return text


def body_text(row: pd.Series) -> str:
    """``new: size 8->9, joints 3->4``, ``kept from g0-i2, new brain`` or ``initial``.

    The brain is the oscillators the genotype sets: a body can stay while they change.
    """
    if row["body"] == "kept":
        brain = ", new brain" if row["brain"] == "new" else ""
        return f"kept from {short_id(str(row['kept_from']))}{brain}"
    if row["body"] == "new":
        return f"new: {row['body_change']}" if row["body_change"] else "new (same counts)"
    return str(row["body"])


def _cell(frame: pd.DataFrame, row: str, column: str) -> Any:
    # One value of an id-indexed frame; pandas types it as any scalar.
    return frame.at[row, column]


def _counted_change(by_id: pd.DataFrame, parent: str, child: str) -> str:
    parts = []
    for name in COUNTED:
        before, after = _cell(by_id, parent, name), _cell(by_id, child, name)
        if not (pd.isna(before) or pd.isna(after)) and int(before) != int(after):
            parts.append(f"{name} {int(before)}->{int(after)}")
    return ", ".join(parts)


def short_id(robot_id: str) -> str:
    """``battery-r0-g3-i12`` -> ``g3-i12``: enough within one run's lineage."""
    head, sep, tail = robot_id.rpartition("-g")
    return f"g{tail}" if sep and head else robot_id


# --- the views: a figure and a table -------------------------------------------------------

LINEAGE_COLUMNS = 6  # ancestors drawn per generation; the CSV lists them all
MAX_ROWS = 30  # generations drawn per lineage; a longer one keeps those where the body changed


def lineages(data: AnalysisData, robot: str | None = None) -> list[Lineage]:
    """The lineage of ``robot``, or of each experiment's best final robot."""
    if robot is not None:
        return [lineage(data, robot)]
    require_robots(data, "the lineage")
    names = sorted(str(n) for n in data.population["experiment"].unique())
    if not names:
        raise UsageError("lineage: the database holds no stored generation")
    return [lineage(data, best_final_robot(data, name)) for name in names]


def lineage_frame(found: Sequence[Lineage], drawn: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """The ancestors of every lineage in one frame: the robot each lineage is of, and
    whether the figure draws the ancestor."""
    keep = ["experiment", "repetition", "robot_id", "born", "parents", "depth", "on_line"]
    keep += ["speed", "remaining_charge", "valid", "joints", "bricks", "size"]
    parts = []
    for item, shown in zip(found, drawn, strict=True):
        part = item.ancestors[[c for c in keep if c in item.ancestors.columns]].copy()
        part.insert(0, "lineage_of", item.robot_id)
        part["drawn"] = part["robot_id"].isin(shown["robot_id"])
        part = part.merge(item.line[["robot_id", *BIRTH_COLUMNS]], on="robot_id", how="left")
        parts.append(part.sort_values(["born", "robot_id"], ascending=[True, True]))
    return pd.concat(parts, ignore_index=True)


def drawn_ancestors(item: Lineage) -> pd.DataFrame:
    """The ancestors the figure draws: per generation, the line's robot first, then the
    nearest others, at most :data:`LINEAGE_COLUMNS`; at most :data:`MAX_ROWS` generations."""
    rows = item.ancestors.sort_values(
        ["born", "on_line", "depth", "speed", "robot_id"],
        ascending=[True, False, True, False, True],
    )
    changed = set(item.line.loc[item.line["body"] == "new", "generation"])
    generations = _chosen_generations(sorted(int(g) for g in rows["born"].unique()), changed)
    rows = rows[rows["born"].isin(generations)]
    return rows.groupby("born", sort=True).head(LINEAGE_COLUMNS).reset_index(drop=True)


def _chosen_generations(generations: list[int], preferred: set[int]) -> list[int]:
    """All of ``generations`` if few enough; else the first, the last and the preferred
    ones, then others, each group evenly spread, up to :data:`MAX_ROWS` in all."""
    if len(generations) <= MAX_ROWS:
        return generations
    chosen = {generations[0], generations[-1]}
    for group in (sorted(preferred & set(generations)), generations):
        rest = [g for g in group if g not in chosen]
        chosen |= set(_spread(rest, MAX_ROWS - len(chosen)))
    return sorted(chosen)


def _spread(items: list[int], count: int) -> list[int]:
    """``count`` of ``items`` (all if fewer), evenly spaced from the first."""
    if count <= 0:
        return []
    if count >= len(items):
        return items
    step = len(items) / count
    return [items[int(k * step)] for k in range(count)]


def lineage_view(
    data: AnalysisData, robot: str | None = None
) -> tuple[Figure, pd.DataFrame, tuple[str, ...]]:
    """The lineage figure, the ancestors it covers (with a ``drawn`` flag) and notes."""
    found = lineages(data, robot)
    drawn = [drawn_ancestors(item) for item in found]
    ids = sorted({str(r) for part in drawn for r in part["robot_id"]})
    genotypes = data.genotypes(ids)
    figure = draw_lineages(found, drawn, genotypes, data)
    notes = tuple(_notes(item, part) for item, part in zip(found, drawn, strict=True))
    return figure, lineage_frame(found, drawn), notes


def _notes(item: Lineage, drawn: pd.DataFrame) -> str:
    births = item.line[item.line["body"] != "initial"]
    new = int((births["body"] == "new").sum())
    total = len(item.ancestors)
    generations = int(item.ancestors["born"].nunique())
    return (
        f"{item.experiment} {short_id(item.robot_id)}: ancestry of {_count(total, 'robot')} "
        f"(itself included) over {_count(generations, 'generation')}, {len(drawn)} drawn; "
        f"births on the line of descent: {len(births)}, body changed in {new}"
    )


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def draw_lineages(
    found: Sequence[Lineage],
    drawn: Sequence[pd.DataFrame],
    genotypes: Mapping[str, str],
    data: AnalysisData,
) -> Figure:
    """One block per lineage, side by side: a row per generation, oldest at the top."""
    from revolt.analysis.bodies import same_scale

    columns = [int(part.groupby("born").size().max()) for part in drawn]
    # Two cells' width at least, so that a block's two-line title fits above it.
    widths = [max(n, 2) for n in columns]
    rows = [int(part["born"].nunique()) for part in drawn]
    # Room for the figure's title and the key below the blocks.
    size = (max(1.3 * sum(widths), 4.0), 1.35 * max(rows) + 1.8)
    fig = Figure(figsize=size, layout="constrained")
    fig.suptitle("Lineages: ancestors by generation, oldest on top", fontsize=11)
    add_key(fig, line_key())
    blocks = fig.subfigures(1, len(found), squeeze=False, width_ratios=widths)[0]
    axes_drawn = []
    for block, item, part, width in zip(blocks, found, drawn, columns, strict=True):
        config = experiment_config(data, item.experiment)
        grid = block.subplots(max(rows), width, squeeze=False)
        axes_drawn += _draw_block(block, grid, item, part, genotypes, config)
    same_scale(axes_drawn)
    return fig


def _draw_block(
    block: Any,
    grid: Any,
    item: Lineage,
    part: pd.DataFrame,
    genotypes: Mapping[str, str],
    config: ExperimentConfig | None,
) -> list[Any]:
    """Draw one lineage into ``grid`` (as many rows as the longest lineage, so that a cell
    has the same size in every block), oldest generation at the top."""
    from revolt.analysis.bodies import rebuild
    from revolt.body import draw_body

    generations = sorted(int(g) for g in part["born"].unique())
    block.suptitle(
        f"{item.experiment} r{item.repetition}\nancestry of {short_id(item.robot_id)}",
        fontsize=10,
    )
    for ax in grid.ravel():
        ax.set_axis_off()
    line_axes = []
    for row, generation in enumerate(generations):
        robots = part[part["born"] == generation]
        for ax, (_, robot) in zip(grid[row], robots.iterrows(), strict=False):
            draw_body(rebuild(genotypes[str(robot["robot_id"])], config).body, ax)
            _label(ax, robot)
            if bool(robot["on_line"]):
                line_axes.append(ax)
    _connect(block, line_axes)
    return [ax for ax in grid.ravel() if ax.patches]


def _label(ax: Any, robot: pd.Series) -> None:
    on_line = bool(robot["on_line"])
    text = (
        f"{short_id(str(robot['robot_id']))}\n"
        f"{float(robot['speed']):.2f} cm/s, {float(robot['remaining_charge']):.1f} J"
    )
    ax.set_title(
        text,
        fontsize=6.5,
        fontweight="bold" if on_line else "normal",
        color=LINE_COLOUR if on_line else "black",
    )
    if on_line:
        ax.add_patch(
            Rectangle((0, 0), 1, 1, transform=ax.transAxes, fill=False, lw=1.2, ec=LINE_COLOUR)
        )


def _connect(block: Any, line_axes: list[Any]) -> None:
    # The line of descent, parent (above) to child (below), drawn between the cells.
    for parent, child in itertools.pairwise(line_axes):
        block.add_artist(
            ConnectionPatch(
                xyA=(0.5, 0.0),
                coordsA=parent.transAxes,
                xyB=(0.5, 1.0),
                coordsB=child.transAxes,
                color=LINE_COLOUR,
                lw=1.0,
                alpha=0.6,
            )
        )


def lineage_table_frame(
    data: AnalysisData, robot: str | None = None
) -> tuple[pd.DataFrame, tuple[str, ...]]:
    """The births along each line of descent (robot first, back to generation 0), and notes.

    One row per birth: experiment, generation, robot, how it was made (operator and
    parents), whether its body changed (and how its counts moved), speed and charge.
    Every detail (rules inherited from each parent) is in the lineage figure's CSV.
    """
    found = lineages(data, robot)
    parts = []
    for item in found:
        line = item.line
        parts.append(
            pd.DataFrame(
                {
                    "experiment": item.experiment,
                    "generation": line["generation"],
                    "robot": [short_id(r) for r in line["robot_id"]],
                    "made_by": [made_by(row) for _, row in line.iterrows()],
                    "body": [body_text(row) for _, row in line.iterrows()],
                    "speed": line["speed"],
                    "remaining_charge": line["remaining_charge"],
                }
            )
        )
    notes = tuple(_notes(item, drawn_ancestors(item)) for item in found)
    return pd.concat(parts, ignore_index=True), notes
