"""The original as it ran: evaluation time crossed with the energy measure.

    .venv/bin/python studies/factorial/factorial.py \\
        --cell runs/paper-mujoco.db --cell runs/measure-original-mujoco.db \\
        --cell runs/paper-mujoco-30s.db --cell runs/as-run-mujoco.db \\
        --cell 30s-original-cal30=runs/as-run-mujoco-cal30.db --out studies/factorial/results

Each database is one cell: the paper's two experiments (``baseline`` and ``battery``) at
the paper's scale, under one evaluation time (``simulation.duration``) and one energy
measure (``simulation.power``), its battery calibrated as its profile says. A cell is
named ``NAME=PATH``, or else from its stored config (``60s-positive``, ``30s-original``);
a cell with another's window and measure but a smaller battery is the calibration's
sensitivity cell (named by its capacity, ``30s-original-6_03J``, unless given a name).

Per cell, experiment and finished repetition, from the valid robots of the final
generation: the median speed and its spread, the fastest robot, the robots faster than
the paper's 7 cm/s and their mean joints (Table 1), the mean speed of 9-joint robots
(Table 2), the median joints, remaining charge and balance, the share that ran dry and
the distinct bodies.

Every cell draws its random streams from the same seed and experiment names, so
repetition r of an experiment starts from the same initial population in every cell (the
script checks this: generation 0 must hold the same genotypes); across cells,
repetitions are compared pair by pair (Wilcoxon signed-rank). Within a cell, the two
experiments draw their own streams: battery against baseline is Mann-Whitney U. The
families, each Holm-corrected:

- ``<cell>: findings``: the paper's findings, battery against baseline, in one cell;
- ``<cell>: reproduction``: the battery's median speed against the paper's 3.95 cm/s
  (signed-rank of the per-repetition medians minus 3.95) and Table 2's direction;
- ``factorial: <value>``: for one value, the window's effect under each measure, the
  measure's under each window, their interaction (the signed-rank test of each
  repetition's difference of differences: (30 s original - 30 s positive) - (60 s
  original - 60 s positive)), and the calibration's effect (the sensitivity cell against
  the cell of its window and measure).

Writes ``per_repetition.csv``, ``overview.csv`` (per cell and experiment, the median over
repetitions of each value and its range), ``tables.csv`` (Tables 1 and 2 pooled over
repetitions as the paper gives them), ``tests.csv`` and ``study.md`` under ``--out``; the
first three and ``tests.csv`` have an ``id`` column that pages quote figures by.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from revolt.analysis.data import experiment_config, final_generation
from revolt.analysis.families import adjust, markdown, test_row
from revolt.analysis.queries import load_analysis
from revolt.analysis.repetitions import identities
from revolt.config import ExperimentConfig
from revolt.measures import valid_mask
from revolt.store import open_store

#: The paper's figures: the battery's median speed (cm/s), Table 1's threshold (cm/s) and
#: Table 2's joints, and Tables 1 and 2 themselves (robots, mean joints or speed, SD).
PAPER_BATTERY_MEDIAN = 3.95
THRESHOLD = 7.0
MOST_JOINTS = 9
PAPER_TABLE1 = {"battery": (9, 7.44, 2.35), "baseline": (91, 8.88, 0.32)}
PAPER_TABLE2 = {"battery": (71, 5.35, 1.29), "baseline": (940, 4.33, 2.0)}
SEED = 0
EXPERIMENTS = ("baseline", "battery")
#: The values the factorial tests, (experiment, column).
RESPONSES = (
    ("battery", "median_speed"),
    ("baseline", "median_speed"),
    ("battery", "ran_dry"),
    ("battery", "median_joints"),
    ("battery", "bodies"),
    ("baseline", "above_threshold"),
    ("both", "table2_difference"),
)
#: The paper's findings, battery against baseline within a cell.
FINDINGS = (
    "median_speed",
    "speed_iqr",
    "median_charge",
    "median_joints",
    "median_balance",
    "bodies",
    "ran_dry",
)


@dataclass(frozen=True)
class Cell:
    """One database of the factorial: its window (s), measure and capacity (J)."""

    path: Path
    window: float
    measure: str
    capacity: float
    name: str = ""
    #: Another cell has the same window and measure with a larger capacity (the 60 s
    #: calibration): this one is the calibration's sensitivity cell.
    sensitivity: bool = False

    @property
    def factors(self) -> tuple[float, str]:
        return self.window, self.measure


def cell_of(path: Path, config: ExperimentConfig, label: str = "") -> Cell:
    simulation = config.simulation
    window, measure = float(simulation.duration), str(simulation.power)
    return Cell(path, window, measure, float(simulation.capacity), label)


def named(cells: Sequence[Cell]) -> list[Cell]:
    """Each cell named by its window and measure unless it was given a name; a cell with
    the window and measure of another but a smaller battery is the calibration's
    sensitivity cell, named by its capacity unless given a name."""
    out = []
    for cell in cells:
        others = [c for c in cells if c.factors == cell.factors and c.capacity > cell.capacity]
        name = cell.name or f"{cell.window:g}s-{cell.measure}"
        if others and not cell.name:
            name = f"{name}-{cell.capacity:g}J".replace(".", "_")
        out.append(Cell(cell.path, cell.window, cell.measure, cell.capacity, name, bool(others)))
    if len({c.name for c in out}) != len(out):
        raise SystemExit("two cells have one name: name them (--cell NAME=PATH)")
    return out


def load_cell(
    given: str,
) -> tuple[Cell, pd.DataFrame, dict[tuple[str, int], frozenset[str]]]:
    """A cell (``PATH`` or ``NAME=PATH``), its per-repetition values, and each
    repetition's initial genotypes."""
    label, _, rest = given.rpartition("=") if "=" in given else ("", "", given)
    path = Path(rest)
    with open_store(path, create=False) as store:
        data = load_analysis(store, finished=True)
        configs = {name: experiment_config(data, name) for name in EXPERIMENTS}
        missing = [name for name, config in configs.items() if config is None]
        if missing:
            raise SystemExit(f"{path}: no experiment {', '.join(missing)}")
        final = final_generation(data)
        keyed = identities(data, final[valid_mask(final)])
        first = final_generation(data, 0)
        genotypes = data.genotypes([str(i) for i in dict.fromkeys(first["robot_id"])])
    starts = {
        _key(group): frozenset(genotypes[str(i)] for i in group["robot_id"])
        for _, group in first.groupby(["experiment", "repetition"])
    }
    config = configs["battery"]
    assert config is not None
    cell = cell_of(path, config, label)
    rows = [
        {"experiment": _key(robots)[0], "repetition": _key(robots)[1], **values(robots)}
        for _, robots in keyed.groupby(["experiment", "repetition"])
    ]
    return cell, pd.DataFrame(rows), starts


def _key(group: pd.DataFrame) -> tuple[str, int]:
    """The experiment and repetition of a group of one repetition's robots."""
    return str(group["experiment"].iloc[0]), int(group["repetition"].iloc[0])


def values(robots: pd.DataFrame) -> dict[str, float]:
    """A repetition's values, from its valid final robots (with ``body`` keys)."""
    speed = robots["speed"].astype(float)
    joints = robots["joints"].astype(float)
    fast = robots[speed > THRESHOLD]
    most = speed[joints == MOST_JOINTS]
    return {
        "robots": float(len(robots)),
        "median_speed": float(speed.median()),
        "speed_iqr": float(speed.quantile(0.75) - speed.quantile(0.25)),
        "fastest": float(speed.max()),
        "above_threshold": float(len(fast)),
        "above_threshold_joints": float(fast["joints"].astype(float).mean())
        if len(fast)
        else math.nan,
        "nine_joint_robots": float(len(most)),
        "nine_joint_speed": float(most.mean()) if len(most) else math.nan,
        "median_joints": float(joints.median()),
        "median_charge": float(robots["remaining_charge"].astype(float).median()),
        "median_balance": float(robots["balance"].astype(float).median()),
        "ran_dry": float(robots["depleted"].astype(bool).mean()),
        "bodies": float(robots["body"].nunique()),
    }


def per_cell(cells: Sequence[Cell], frames: Sequence[pd.DataFrame]) -> pd.DataFrame:
    parts = [frame.assign(cell=cell.name) for cell, frame in zip(cells, frames, strict=True)]
    summary = pd.concat(parts, ignore_index=True)
    speeds = summary.set_index(["cell", "repetition", "experiment"])["nine_joint_speed"]
    wide = speeds.unstack("experiment").reindex(columns=list(EXPERIMENTS))
    differences = (wide["battery"] - wide["baseline"]).rename("table2_difference")
    summary = summary.merge(differences.reset_index(), on=["cell", "repetition"], how="left")
    return summary[["cell", *[c for c in summary.columns if c != "cell"]]]


def check_paired(
    cells: Sequence[Cell], starts: Sequence[dict[tuple[str, int], frozenset[str]]]
) -> list[str]:
    """Repetitions whose initial population differs between cells (none: all paired)."""
    differ = []
    reference = starts[0]
    for cell, mine in zip(cells[1:], starts[1:], strict=True):
        for key, genotypes in mine.items():
            if key in reference and reference[key] != genotypes:
                differ.append(f"{cell.name} {key[0]} r{key[1]}")
    return differ


def series(summary: pd.DataFrame, cell: str, experiment: str, column: str) -> pd.Series:
    mine = summary[summary["cell"] == cell]
    if experiment != "both":
        mine = mine[mine["experiment"] == experiment]
    else:
        mine = mine.drop_duplicates("repetition")
    return mine.set_index("repetition")[column].astype(float).dropna()


def paired_values(a: pd.Series, b: pd.Series) -> tuple[list[float], list[float]]:
    shared = sorted(set(a.index) & set(b.index))
    return [float(a[r]) for r in shared], [float(b[r]) for r in shared]


def findings_tests(summary: pd.DataFrame, cells: Sequence[Cell]) -> list[dict[str, object]]:
    rows = []
    for cell in cells:
        for column in FINDINGS:
            x = series(summary, cell.name, "battery", column).tolist()
            y = series(summary, cell.name, "baseline", column).tolist()
            rows.append(
                test_row(
                    f"{cell.name}: findings",
                    column,
                    "battery vs baseline",
                    x,
                    y,
                    paired=False,
                    seed=SEED,
                )
            )
    return rows


def reproduction_tests(summary: pd.DataFrame, cells: Sequence[Cell]) -> list[dict[str, object]]:
    rows = []
    for cell in cells:
        family = f"{cell.name}: reproduction"
        speed = series(summary, cell.name, "battery", "median_speed").tolist()
        paper = [PAPER_BATTERY_MEDIAN] * len(speed)
        rows.append(
            test_row(
                family,
                "battery median_speed",
                "cell vs the paper's 3.95",
                speed,
                paper,
                paired=True,
                seed=SEED,
            )
        )
        x = series(summary, cell.name, "battery", "nine_joint_speed").tolist()
        y = series(summary, cell.name, "baseline", "nine_joint_speed").tolist()
        rows.append(
            test_row(
                family,
                "Table 2: 9-joint mean speed",
                "battery vs baseline",
                x,
                y,
                paired=False,
                seed=SEED,
            )
        )
    return rows


def factorial_tests(summary: pd.DataFrame, cells: Sequence[Cell]) -> list[dict[str, object]]:
    """Per response: the simple effects of window and measure, their interaction and the
    calibration, each paired by repetition."""
    rows = []
    for experiment, column in RESPONSES:
        rows += _response_tests(Response(summary, cells, experiment, column))
    return rows


@dataclass(frozen=True)
class Response:
    """One value of one experiment across the cells."""

    summary: pd.DataFrame
    cells: Sequence[Cell]
    experiment: str
    column: str

    @property
    def family(self) -> str:
        return f"factorial: {self.experiment} {self.column}"

    @property
    def by(self) -> dict[tuple[float, str], str]:
        return {cell.factors: cell.name for cell in self.cells if not cell.sensitivity}

    def of(self, name: str) -> pd.Series:
        return series(self.summary, name, self.experiment, self.column)

    def test(self, what: str, a: pd.Series, b: pd.Series) -> dict[str, object]:
        x, y = paired_values(a, b)
        return test_row(self.family, self.column, what, x, y, paired=True, seed=SEED)


def _response_tests(response: Response) -> list[dict[str, object]]:
    by = response.by
    windows = sorted({w for w, _ in by})
    # The original's measure first, so a positive difference means it is higher.
    measures = sorted({m for _, m in by}, key=lambda m: m != "original")
    rows = []
    if len(windows) == 2:
        short, long = windows
        for measure in measures:
            if {(short, measure), (long, measure)} <= set(by):
                what = f"window {short:g} vs {long:g} s ({measure})"
                rows.append(
                    response.test(
                        what, response.of(by[short, measure]), response.of(by[long, measure])
                    )
                )
    if len(measures) == 2:
        first, second = measures
        for window in windows:
            if {(window, first), (window, second)} <= set(by):
                what = f"measure {first} vs {second} ({window:g} s)"
                rows.append(
                    response.test(
                        what, response.of(by[window, first]), response.of(by[window, second])
                    )
                )
        if len(windows) == 2 and len(by) == 4:
            effects = [
                _difference(response.of(by[w, first]), response.of(by[w, second])) for w in windows
            ]
            what = f"interaction: measure effect at {windows[0]:g} s vs at {windows[1]:g} s"
            rows.append(response.test(what, effects[0], effects[1]))
    for cell in response.cells:
        if cell.sensitivity and cell.factors in by:
            what = f"calibration {cell.name} vs {by[cell.factors]}"
            rows.append(response.test(what, response.of(cell.name), response.of(by[cell.factors])))
    return rows


def _difference(a: pd.Series, b: pd.Series) -> pd.Series:
    shared = sorted(set(a.index) & set(b.index))
    return pd.Series([float(a[r]) - float(b[r]) for r in shared], index=shared)


def pooled_tables(cells: Sequence[Cell], keyed_summary: pd.DataFrame) -> pd.DataFrame:
    """Tables 1 and 2 per cell pooled over repetitions, beside the paper's figures."""
    rows = []
    for cell in cells:
        mine = keyed_summary[keyed_summary["cell"] == cell.name]
        for experiment in EXPERIMENTS:
            exp = mine[mine["experiment"] == experiment]
            fast = exp["above_threshold"].sum()
            joints = (
                (exp["above_threshold"] * exp["above_threshold_joints"]).sum() / fast
                if fast
                else math.nan
            )
            nine = exp["nine_joint_robots"].sum()
            speed = (
                (exp["nine_joint_robots"] * exp["nine_joint_speed"]).sum() / nine
                if nine
                else math.nan
            )
            rows.append(
                {
                    "id": f"{cell.name}/{experiment}",
                    "cell": cell.name,
                    "experiment": experiment,
                    "repetitions": len(exp),
                    "above_7": int(fast),
                    "above_7_mean_joints": float(joints),
                    "paper_above_7": PAPER_TABLE1[experiment][0],
                    "paper_mean_joints": PAPER_TABLE1[experiment][1],
                    "nine_joint": int(nine),
                    "nine_joint_mean_speed": float(speed),
                    "paper_nine_joint": PAPER_TABLE2[experiment][0],
                    "paper_nine_joint_speed": PAPER_TABLE2[experiment][1],
                }
            )
    return pd.DataFrame(rows)


#: The values the overview gives per cell and experiment.
OVERVIEW = (
    "median_speed",
    "fastest",
    "above_threshold",
    "nine_joint_speed",
    "median_joints",
    "ran_dry",
    "bodies",
    "median_balance",
    "median_charge",
)


def overview(summary: pd.DataFrame, cells: Sequence[Cell]) -> pd.DataFrame:
    """Per cell and experiment (``id`` "cell/experiment"): the median over repetitions of
    each value, and its least and largest."""
    rows = []
    for cell in cells:
        for experiment in EXPERIMENTS:
            mine = summary[(summary["cell"] == cell.name) & (summary["experiment"] == experiment)]
            row: dict[str, object] = {
                "id": f"{cell.name}/{experiment}",
                "cell": cell.name,
                "experiment": experiment,
                "repetitions": len(mine),
            }
            for column in OVERVIEW:
                v = mine[column].astype(float).dropna()
                row[f"{column}_median"] = float(v.median()) if len(v) else math.nan
                row[f"{column}_min"] = float(v.min()) if len(v) else math.nan
                row[f"{column}_max"] = float(v.max()) if len(v) else math.nan
            rows.append(row)
    return pd.DataFrame(rows)


def overview_text(frame: pd.DataFrame) -> pd.DataFrame:
    """The overview to read: each value as "median [least, largest]"."""
    out = frame[["cell", "experiment", "repetitions"]].copy()
    for column in OVERVIEW:
        out[column] = [
            "-" if math.isnan(m) else f"{m:.3g} [{lo:.3g}, {hi:.3g}]"
            for m, lo, hi in zip(
                frame[f"{column}_median"],
                frame[f"{column}_min"],
                frame[f"{column}_max"],
                strict=True,
            )
        ]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument(
        "--cell", action="append", required=True, help="a cell's database: PATH or NAME=PATH"
    )
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    loaded = [load_cell(path) for path in args.cell]
    cells = named([cell for cell, _, _ in loaded])
    differ = check_paired(cells, [starts for _, _, starts in loaded])
    if differ:
        raise SystemExit(f"initial populations differ between cells: {', '.join(differ[:5])}")
    summary = per_cell(cells, [frame for _, frame, _ in loaded])
    rows = (
        findings_tests(summary, cells)
        + reproduction_tests(summary, cells)
        + factorial_tests(summary, cells)
    )
    compared = adjust(rows)
    tables = pooled_tables(cells, summary)
    overall = overview(summary, cells)
    args.out.mkdir(parents=True, exist_ok=True)
    summary.to_csv(args.out / "per_repetition.csv", index=False)
    overall.to_csv(args.out / "overview.csv", index=False)
    tables.to_csv(args.out / "tables.csv", index=False)
    compared.to_csv(args.out / "tests.csv", index=False)
    cells_text = markdown(
        pd.DataFrame(
            [
                {
                    "cell": c.name,
                    "database": c.path.name,
                    "window_s": c.window,
                    "measure": c.measure,
                    "capacity_J": c.capacity,
                }
                for c in cells
            ]
        )
    )
    text = "\n\n".join(
        (
            cells_text,
            "Repetition r of an experiment starts from the same population in every cell.",
            markdown(overview_text(overall)),
            markdown(tables.drop(columns=["id"])),
            markdown(compared.drop(columns=["id", "first", "second"])),
        )
    )
    (args.out / "study.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
