"""
Selection, grouping and statistics across seeds.

Point estimates (mean, median over runs, IQM, probability of improvement) are computed with numpy / scipy; the IQM
and the probability of improvement are rliable's formulas (``tests/test_analysis.py`` checks them against rliable's
``metrics`` where rliable is installed). Confidence intervals are stratified percentile bootstraps, the method of
rliable's ``StratifiedBootstrap`` (runs resampled with replacement within each stratum, here the env), done with
numpy: ``rliable.library`` imports ``arch``, and arch 7.2 (the newest that rliable 1.2 accepts) does not import on
pandas 3. A group of one run gets its value and no interval.
"""

from __future__ import annotations

import fnmatch
import json
import math
import re
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
import scipy.stats

from sb3_lex.analysis.load import Curve, LoadProblem, Run
from sb3_lex.analysis.tags import parse_objective_names

__all__ = [
    "CurveStats",
    "Group",
    "ScoreStats",
    "aggregate_scores",
    "bootstrap_interval",
    "curve_statistics",
    "final_score",
    "group_runs",
    "interquartile_mean",
    "lower_is_better",
    "metric_curve",
    "probability_of_improvement",
    "select_runs",
]

X_AXES = ("timesteps", "episodes")
_CONDITION = re.compile(r"^\s*(?P<key>[^=!<>]+?)\s*(?P<op>==|!=|>=|<=|=|>|<)\s*(?P<value>.*?)\s*$")


# --- selection and grouping -----------------------------------------------------------------------------------------


def _normalise(value: Any) -> str:
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value, separators=(",", ":"), sort_keys=True)
    return str(value).replace(" ", "") if isinstance(value, str) and value.startswith("[") else str(value)


def _as_number(value: Any) -> float | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return float(value)
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def _matches(value: Any, op: str, wanted: str) -> bool:
    if value is None:
        return False
    number, wanted_number = _as_number(value), _as_number(wanted)
    if op in (">", "<", ">=", "<="):
        if number is None or wanted_number is None:
            return False
        return {
            ">": number > wanted_number,
            "<": number < wanted_number,
            ">=": number >= wanted_number,
            "<=": number <= wanted_number,
        }[op]
    if number is not None and wanted_number is not None and not isinstance(value, str):
        equal = math.isclose(number, wanted_number, rel_tol=1e-12, abs_tol=0.0)
    elif isinstance(value, bool):
        equal = str(value).lower() == wanted.lower()
    else:
        equal = _normalise(value) == _normalise(wanted) or fnmatch.fnmatchcase(str(value), wanted)
    return equal if op in ("=", "==") else not equal


def select_runs(runs: Sequence[Run], where: Sequence[str] = (), tags: Sequence[str] = ()) -> list[Run]:
    """
    The runs that satisfy every condition.

    :param runs: the runs
    :param where: conditions ``key=value``, ``key!=value``, ``key>=number`` (``>``, ``<``, ``<=`` too) on a run's
        fields (:meth:`RunTags.fields`: label, env, algo, seed, objectives, model, reward, size, hyperparameters);
        ``=`` also takes shell wildcards (``label=Ant*``). A run without the key fails the condition.
    :param tags: tags every selected run has (``LEX``, ``20S``, ``HLT,5FWD,CST``, ``512,128``; brackets optional)
    :return: the selected runs, in the given order
    :raises ValueError: for a condition that does not parse, or a key that no run has (the message lists the keys)
    """
    conditions = []
    for text in where:
        match = _CONDITION.match(text)
        if not match:
            raise ValueError(f"cannot parse condition {text!r}; expected key=value, key!=value, key>=number, ...")
        conditions.append((match["key"], match["op"], match["value"]))
    all_fields = [run.tags.fields() for run in runs]
    known = set().union(*all_fields) if all_fields else set()
    for key, _, _ in conditions:
        if runs and key not in known:
            raise ValueError(f"no run has the key {key!r}; keys: {sorted(known)}")
    wanted_tags = [tag.strip().strip("[]") for tag in tags]
    selected = []
    for run, fields in zip(runs, all_fields, strict=True):
        if all(_matches(fields.get(key), op, value) for key, op, value in conditions) and all(
            tag in run.tags.tag_set for tag in wanted_tags
        ):
            selected.append(run)
    return selected


@dataclass
class Group:
    """
    Runs that share the values of the grouping keys (seeds of one configuration, by default).

    :param name: readable name (the label, or ``key=value, ...``)
    :param key: the grouping values, in the order of the keys
    :param runs: its runs
    """

    name: str
    key: tuple[tuple[str, Any], ...]
    runs: list[Run] = field(default_factory=list)

    @property
    def kind(self) -> str:
        """``lexicographic`` when every run is, ``scalar`` when none is, ``mixed`` otherwise."""
        flags = {run.tags.is_lexicographic for run in self.runs}
        return "mixed" if len(flags) > 1 else ("lexicographic" if flags == {True} else "scalar")

    @property
    def objectives(self) -> str | None:
        """The runs' objectives spec when they share one."""
        specs = {run.tags.objectives for run in self.runs}
        return specs.pop() if len(specs) == 1 else None

    def label_tags(self) -> dict[str, Any]:
        """Tags shared by every run of the group (env, algo, objectives, model, size), for display."""
        shared: dict[str, Any] = {}
        for key in ("env", "algo", "objectives", "model", "size"):
            values = {_normalise(run.tags.fields()[key]) for run in self.runs}
            if len(values) == 1:
                value = self.runs[0].tags.fields()[key]
                if value is not None:
                    shared[key] = value
        return shared


def group_runs(runs: Sequence[Run], by: Sequence[str] = ("label",)) -> tuple[list[Group], list[LoadProblem]]:
    """
    Group runs by the values of some keys.

    :param runs: the runs
    :param by: the keys (fields of :meth:`RunTags.fields`; default: the label, i.e. one group per configuration)
    :return: the groups (in order of first appearance) and a problem for each run that lacks one of the keys (it is
        left out rather than merged into a group of unknowns)
    :raises ValueError: for an empty ``by``, or a key that no run has (the message lists the keys)
    """
    if not by:
        raise ValueError("group_runs needs at least one key")
    known = set().union(*(run.tags.fields() for run in runs)) if runs else set()
    for key in by:
        if runs and key not in known:
            raise ValueError(f"no run has the key {key!r} to group by; keys: {sorted(known)}")
    groups: dict[tuple[tuple[str, Any], ...], Group] = {}
    problems = []
    for run in runs:
        fields = run.tags.fields()
        missing = [key for key in by if fields.get(key) is None]
        if missing:
            problems.append(
                LoadProblem(
                    str(run.path), "not grouped", f"run {run.name!r} has no {missing}; left out of the groups", "skipped"
                )
            )
            continue
        key = tuple((name, _normalise(fields[name])) for name in by)
        if key not in groups:
            name = str(fields[by[0]]) if len(by) == 1 else ", ".join(f"{k}={fields[k]}" for k in by)
            groups[key] = Group(name=name, key=key)
        groups[key].runs.append(run)
    return list(groups.values()), problems


# --- metrics of a run -----------------------------------------------------------------------------------------------


def metric_curve(run: Run, metric: str) -> Curve | None:
    """
    A metric of a run: a TensorBoard tag, or ``test_phase/<column>`` of the test phase's ``episodes.csv`` (steps
    are the episode numbers; ``test_phase/cutoff_<kind>`` is 1 for the episodes that cut-off ended).

    :param run: the run
    :param metric: the metric name
    :return: the curve, None when the run does not have it
    """
    if metric.startswith("test_phase/"):
        frame = run.test_episodes
        column = metric.split("/", 1)[1]
        if frame is None or len(frame) == 0:
            return None
        steps = frame["episode"].to_numpy(dtype=np.int64) if "episode" in frame else np.arange(len(frame), dtype=np.int64)
        if column.startswith("cutoff_") and "cutoff" in frame:
            return Curve(steps, (frame["cutoff"].astype(str) == column[len("cutoff_") :]).to_numpy(dtype=np.float64))
        if column not in frame or not pd.api.types.is_numeric_dtype(frame[column]):
            return None
        return Curve(steps, frame[column].to_numpy(dtype=np.float64))
    return run.scalars.get(metric)


def is_test_metric(metric: str) -> bool:
    """Test-phase metrics are summarised by their mean over the test episodes, not by a final window."""
    return metric.startswith(("test_phase/", "test/"))


def lower_is_better(metric: str) -> bool:
    """Losses and inactive terminations: lower is better; everything else: higher is better."""
    name = metric.lower()
    return "loss" in name or "inactive" in name


def run_length(run: Run) -> int:
    """The last env timestep any training scalar of the run reached (0 when it has none)."""
    ends = [int(curve.steps[-1]) for tag, curve in run.scalars.items() if len(curve.steps) and not is_test_metric(tag)]
    return max(ends, default=0)


def final_score(run: Run, metric: str, end_step: int | None = None, final_fraction: float = 0.1) -> float | None:
    """
    One number per run for a metric.

    Test metrics (``test/...``, ``test_phase/...``): the mean over all their values (the test episodes). Training
    and evaluation metrics: the mean of the values in the last ``final_fraction`` of the steps up to ``end_step``
    (the group's common length, so that runs of unequal length are compared at the same point).

    :param run: the run
    :param metric: the metric
    :param end_step: ignore values after this step (default: none ignored)
    :param final_fraction: the share of the steps averaged, in (0, 1]
    :return: the score, None when the run has no value for the metric
    :raises ValueError: for a final_fraction outside (0, 1]
    """
    if not 0 < final_fraction <= 1:
        raise ValueError(f"final_fraction must be in (0, 1], got {final_fraction}")
    curve = metric_curve(run, metric)
    if curve is None or len(curve.values) == 0:
        return None
    values, steps = curve.values, curve.steps
    finite = np.isfinite(values)
    values, steps = values[finite], steps[finite]
    if len(values) == 0:
        return None
    if is_test_metric(metric):
        return float(np.mean(values))
    if end_step is not None:
        keep = steps <= end_step
        if not keep.any():
            return None
        values, steps = values[keep], steps[keep]
    start = steps[-1] - final_fraction * (steps[-1] - steps[0])
    return float(np.mean(values[steps >= start]))


# --- statistics -----------------------------------------------------------------------------------------------------


def interquartile_mean(scores: np.ndarray | Sequence[float]) -> float:
    """
    IQM: the mean of the middle 50% of the scores (25% trimmed from each end, as ``scipy.stats.trim_mean``).

    :param scores: the scores (any shape, flattened)
    :return: the IQM
    """
    return float(scipy.stats.trim_mean(np.asarray(scores, dtype=np.float64), proportiontocut=0.25, axis=None))


def _iqm_rows(samples: np.ndarray) -> np.ndarray:
    return scipy.stats.trim_mean(samples, proportiontocut=0.25, axis=1)


STATISTICS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "mean": lambda samples: samples.mean(axis=1),
    "median": lambda samples: np.median(samples, axis=1),
    "iqm": _iqm_rows,
}


def _stratified_samples(scores: np.ndarray, strata: np.ndarray | None, reps: int, rng: np.random.Generator) -> np.ndarray:
    """(reps, n) bootstrap samples: within each stratum, its runs drawn with replacement."""
    if strata is None:
        return scores[rng.integers(0, len(scores), size=(reps, len(scores)))]
    columns = []
    for stratum in pd.unique(strata):
        members = np.flatnonzero(strata == stratum)
        columns.append(scores[members[rng.integers(0, len(members), size=(reps, len(members)))]])
    return np.concatenate(columns, axis=1)


def bootstrap_interval(
    scores: np.ndarray | Sequence[float],
    statistic: str = "iqm",
    reps: int = 2000,
    confidence: float = 0.95,
    strata: Sequence[Any] | None = None,
    seed: int = 0,
) -> tuple[float, float]:
    """
    Stratified percentile-bootstrap confidence interval of a statistic of the scores.

    :param scores: one score per run
    :param statistic: ``"mean"``, ``"median"`` or ``"iqm"``
    :param reps: bootstrap resamples
    :param confidence: the interval's coverage, in (0, 1)
    :param strata: one stratum per run (e.g. the env), resampled separately; None: one stratum
    :param seed: seed of the resampling
    :return: (low, high); (nan, nan) for fewer than 2 scores
    :raises ValueError: for an unknown statistic, a bad confidence, reps < 1, or strata of the wrong length
    """
    if statistic not in STATISTICS:
        raise ValueError(f"unknown statistic {statistic!r}; expected one of {sorted(STATISTICS)}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if reps < 1:
        raise ValueError(f"reps must be >= 1, got {reps}")
    array = np.asarray(scores, dtype=np.float64)
    strata_array = None if strata is None else np.asarray(strata)
    if strata_array is not None and len(strata_array) != len(array):
        raise ValueError(f"strata has {len(strata_array)} entries for {len(array)} scores")
    if len(array) < 2:
        return (math.nan, math.nan)
    samples = _stratified_samples(array, strata_array, reps, np.random.default_rng(seed))
    values = STATISTICS[statistic](samples)
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(values, [tail, 100 - tail])
    return float(low), float(high)


def _improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + 0.5 P(X = Y) for each row of x (reps, nx) against the same row of y (reps, ny)."""
    greater = (x[:, :, None] > y[:, None, :]).mean(axis=(1, 2))
    ties = (x[:, :, None] == y[:, None, :]).mean(axis=(1, 2))
    return greater + 0.5 * ties


def probability_of_improvement(
    x: Sequence[float], y: Sequence[float], reps: int = 2000, confidence: float = 0.95, seed: int = 0
) -> tuple[float, float, float]:
    """
    Probability that a run of X scores higher than a run of Y (the Mann-Whitney U statistic over nx * ny; ties count
    one half), with an independent percentile-bootstrap interval (X and Y resampled separately).

    :param x: scores of the runs of X
    :param y: scores of the runs of Y
    :param reps: bootstrap resamples
    :param confidence: the interval's coverage
    :param seed: seed of the resampling
    :return: (probability, low, high); low and high are nan when either side has a single run
    :raises ValueError: when either side is empty
    """
    x_array, y_array = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if len(x_array) == 0 or len(y_array) == 0:
        raise ValueError(f"probability_of_improvement needs scores on both sides, got {len(x_array)} and {len(y_array)}")
    point = float(_improvement(x_array[None], y_array[None])[0])
    if len(x_array) < 2 or len(y_array) < 2:
        return point, math.nan, math.nan
    rng = np.random.default_rng(seed)
    x_samples = x_array[rng.integers(0, len(x_array), size=(reps, len(x_array)))]
    y_samples = y_array[rng.integers(0, len(y_array), size=(reps, len(y_array)))]
    tail = 100 * (1 - confidence) / 2
    low, high = np.percentile(_improvement(x_samples, y_samples), [tail, 100 - tail])
    return point, float(low), float(high)


@dataclass
class ScoreStats:
    """
    Final-performance aggregates of one group on one metric.

    :param scores: one score per run that has the metric
    :param runs: the names of those runs
    :param mean: point estimate: the mean
    :param median: point estimate: the median
    :param iqm: point estimate: the interquartile mean
    :param mean_ci: (low, high) stratified-bootstrap interval of the mean; (nan, nan) for one run
    :param median_ci: the same for the median
    :param iqm_ci: the same for the IQM
    """

    scores: np.ndarray
    runs: list[str]
    mean: float
    median: float
    iqm: float
    mean_ci: tuple[float, float]
    median_ci: tuple[float, float]
    iqm_ci: tuple[float, float]

    @property
    def n(self) -> int:
        """The number of runs."""
        return len(self.scores)


def aggregate_scores(
    scores: Sequence[float],
    runs: Sequence[str] | None = None,
    strata: Sequence[Any] | None = None,
    reps: int = 2000,
    confidence: float = 0.95,
    seed: int = 0,
) -> ScoreStats:
    """
    Mean, median and IQM of one score per run, each with a stratified-bootstrap interval.

    :param scores: one score per run
    :param runs: the runs' names (default: their indices)
    :param strata: one stratum per run (the env), or None
    :param reps: bootstrap resamples
    :param confidence: coverage of the intervals
    :param seed: seed of the resampling
    :return: the aggregates
    :raises ValueError: for no scores
    """
    array = np.asarray(scores, dtype=np.float64)
    if len(array) == 0:
        raise ValueError("aggregate_scores needs at least one score")
    names = list(runs) if runs is not None else [str(i) for i in range(len(array))]
    intervals = {name: bootstrap_interval(array, name, reps, confidence, strata, seed) for name in STATISTICS}
    mean, median, iqm = float(np.mean(array)), float(np.median(array)), interquartile_mean(array)
    return ScoreStats(array, names, mean, median, iqm, intervals["mean"], intervals["median"], intervals["iqm"])


@dataclass
class CurveStats:
    """
    Curves of one group on one metric, resampled to a common x grid.

    :param x: the grid (timesteps or episode numbers)
    :param per_run: (n_runs, len(x)) resampled curves
    :param mean: mean over runs
    :param low: lower end of the percentile-bootstrap interval of the mean at each x (nan for one run)
    :param high: upper end of that interval
    :param runs: the runs' names
    :param trimmed: the runs cut to the common length, with their own last x
    """

    x: np.ndarray
    per_run: np.ndarray
    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray
    runs: list[str]
    trimmed: dict[str, float]

    @property
    def n(self) -> int:
        """The number of runs."""
        return len(self.runs)


def _run_xy(curve: Curve, x_axis: str) -> tuple[np.ndarray, np.ndarray]:
    finite = np.isfinite(curve.values)
    values = curve.values[finite]
    if x_axis == "episodes":
        return np.arange(len(values), dtype=np.float64), values
    return curve.steps[finite].astype(np.float64), values


def _binned(x: np.ndarray, y: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Mean of y in the bin around each grid point; empty bins inside the run's own x range interpolated from their
    neighbours, bins outside it NaN (a run is never extrapolated)."""
    edges = np.concatenate([[-np.inf], (grid[1:] + grid[:-1]) / 2, [np.inf]])
    keep = (x >= grid[0] - 1e-9) & (x <= grid[-1] + 1e-9)
    index = np.searchsorted(edges, x[keep], side="right") - 1
    sums = np.bincount(index, weights=y[keep], minlength=len(grid))
    counts = np.bincount(index, minlength=len(grid))
    result = np.full(len(grid), np.nan)
    filled = counts > 0
    result[filled] = sums[filled] / counts[filled]
    inside = (grid >= x[0] - (grid[1] - grid[0]) / 2) & (grid <= x[-1] + (grid[1] - grid[0]) / 2)
    missing = inside & ~filled
    if filled.any() and missing.any():
        result[missing] = np.interp(grid[missing], grid[filled], result[filled])
    return result


def curve_statistics(
    runs: Sequence[Run],
    metric: str,
    x_axis: str = "timesteps",
    points: int = 200,
    reps: int = 1000,
    confidence: float = 0.95,
    seed: int = 0,
) -> CurveStats | None:
    """
    Mean curve with a confidence band: each run's values averaged in ``points`` bins up to the x where the shortest
    run ends (longer runs are trimmed, and listed in ``trimmed``), then the mean over the runs that have data at each
    bin (no run is extrapolated) and a percentile-bootstrap interval of that mean where two runs or more have data.
    Runs that do not overlap at all are shown each over its own range.

    :param runs: the group's runs (those without the metric are left out)
    :param metric: the metric
    :param x_axis: ``"timesteps"`` (the logged steps) or ``"episodes"`` (the n-th value of the metric)
    :param points: number of grid points
    :param reps: bootstrap resamples
    :param confidence: coverage of the band
    :param seed: seed of the resampling
    :return: the statistics, None when no run has two finite values of the metric
    :raises ValueError: for an unknown x axis or fewer than 2 points
    """
    if x_axis not in X_AXES:
        raise ValueError(f"unknown x axis {x_axis!r}; expected one of {X_AXES}")
    if points < 2:
        raise ValueError(f"points must be >= 2, got {points}")
    data = []
    for run in runs:
        curve = metric_curve(run, metric)
        if curve is None:
            continue
        x, y = _run_xy(curve, x_axis)
        if len(x) >= 2:
            data.append((run.name, x, y))
    if not data:
        return None
    start = min(x[0] for _, x, _ in data)
    end = min(x[-1] for _, x, _ in data)
    if end <= max(x[0] for _, x, _ in data):
        # the runs do not overlap (e.g. a continued run logged to another folder): show each where it has data
        end = max(x[-1] for _, x, _ in data)
    grid = np.linspace(start, end, points)
    per_run = np.stack([_binned(x, y, grid) for _, x, y in data])
    # a run is "trimmed" when it goes on more than one bin past the common end
    bin_width = (end - start) / (points - 1)
    trimmed = {name: float(x[-1]) for name, x, _ in data if x[-1] > end + bin_width}
    covered = np.isfinite(per_run).sum(axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns: no run covers that x
        mean = np.nanmean(per_run, axis=0)
        if len(data) < 2:
            low = high = np.full(points, np.nan)
        else:
            rng = np.random.default_rng(seed)
            samples = np.nanmean(per_run[rng.integers(0, len(data), size=(reps, len(data)))], axis=1)
            tail = 100 * (1 - confidence) / 2
            low, high = np.full(points, np.nan), np.full(points, np.nan)
            complete = np.isfinite(samples).all(axis=0)  # nanpercentile is slow: only where some runs lack data
            low[complete], high[complete] = np.percentile(samples[:, complete], [tail, 100 - tail], axis=0)
            if not complete.all():
                low[~complete], high[~complete] = np.nanpercentile(samples[:, ~complete], [tail, 100 - tail], axis=0)
    # no band where fewer than two runs have data
    low, high = np.where(covered >= 2, low, np.nan), np.where(covered >= 2, high, np.nan)
    return CurveStats(grid, per_run, mean, low, high, [name for name, _, _ in data], trimmed)


def objective_components(objectives: str | None) -> list[str]:
    """The component names of an objectives spec, in priority order (``[HLT,5FWD,CST]`` -> HLT, FWD, CST)."""
    return [name for _, name in parse_objective_names(objectives)]
