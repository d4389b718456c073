"""``pegexp fit-operator``: a synthetic twin of a person, fitted to the person's trials.

One person (:func:`fit_person`): read the trials (:mod:`pegexp.twin.recording`),
simulate the twin at the design's candidates on those trials
(:mod:`pegexp.twin.simulate`, through the job runner into ``OUT/<label>/design/``),
estimate (:mod:`pegexp.twin.estimate`), then simulate the twin once more at the
estimate (``OUT/<label>/twin/``), which gives the objective at the optimum from real
simulations and the goodness-of-fit figure. Both folders resume like any run: a fit
stopped by Ctrl-C continues where it stopped when run again.

Several persons (:func:`fit_population`): each fitted alone, the same design for
all; the spread of their estimates is the population table
(:mod:`pegexp.twin.write`).
"""

from __future__ import annotations

import dataclasses
import re
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from pegexp.errors import PegexpError
from pegexp.experiment.executor import Executor
from pegexp.experiment.jobs import RunProgress, check_out_dir, run_plan
from pegexp.experiment.store import ResultsDirError
from pegexp.operator.config import PROFILE_NAMES, ProfileConfig
from pegexp.twin import estimate as est
from pegexp.twin.fields import check_fields
from pegexp.twin.recording import Folder, Recording, RecordingError, read_folder
from pegexp.twin.simulate import simulation_plan, statistics_table
from pegexp.twin.statistics import Moments

LABEL_RE = re.compile(r"[^A-Za-z0-9_-]+")


class FitInterrupted(PegexpError):
    """Ctrl-C or SIGTERM during a fit's simulations: every finished one is kept."""


@dataclasses.dataclass(frozen=True)
class PersonFit:
    recording: Recording
    base: ProfileConfig
    base_name: str
    estimate: est.Estimate
    twin_stats: dict[str, np.ndarray]  # the twin's trials at the estimate
    twin_moments: np.ndarray  # (K,) their moments (simulated)
    q_simulated: float  # the objective with the simulated moments
    simulations: int
    wall_time_s: float

    @property
    def label(self) -> str:
        return twin_label(self.recording.label)

    def profile(self) -> ProfileConfig:
        """The twin: the base profile with every identified field at its estimate."""
        e = self.estimate
        chosen = zip(e.fields, e.value, e.identified, strict=True)
        values = {f: float(v) for f, v, ok in chosen if ok}
        return dataclasses.replace(self.base, **values)


def twin_label(label: str) -> str:
    """A label as a protocol name part (letters, digits, _ and -)."""
    return LABEL_RE.sub("-", label).strip("-") or "person"


def base_profile(folder: Folder, name: str) -> ProfileConfig:
    if name not in PROFILE_NAMES:
        choices = ", ".join(PROFILE_NAMES)
        raise RecordingError(f"--profile: {name!r} is not a profile (these are: {choices})")
    return folder.protocol.operator.profile_named(name)


def _run(plan, out: Path, executor: Executor, progress, *, derived: bool = False) -> pd.DataFrame:
    """Run ``plan`` into ``out`` (resuming it); the rows. ``derived``: the plan follows from
    the fit's own results (the twin at the estimate), so a folder of another such plan is
    replaced rather than refused."""
    fresh = False
    if derived:
        try:
            check_out_dir(plan, out, fresh=False)
        except ResultsDirError:
            fresh = True
    summary = run_plan(plan, out, executor=executor, progress=progress, fresh=fresh)
    if summary.interrupted:
        raise FitInterrupted(
            f"interrupted: {summary.done} of {summary.total} simulations are kept in {out};"
            " run the same command again to continue"
        )
    return pd.read_csv(out / plan.csv_name)


def check_out(out: Path, plans: Sequence) -> None:
    """Refuse, before anything is written, folders that hold another fit's simulations."""
    for plan, path in plans:
        check_out_dir(plan, path, fresh=False)


def fit_person(
    rec: Recording,
    base: ProfileConfig,
    base_name: str,
    fields: Sequence[str],
    out: Path,
    executor: Executor,
    *,
    design_size: int | None = None,
    n_boot: int = est.BOOTSTRAPS,
    progress: Callable[[RunProgress], None] | None = None,
) -> PersonFit:
    """Fit ``fields`` of ``base`` to the person's trials ``rec`` (module docstring)."""
    started = time.perf_counter()
    fields = check_fields(tuple(fields))
    size = design_size or est.default_design_size(len(fields))
    candidates = est.design_points(fields, size)
    label = twin_label(rec.label)
    design = simulation_plan(
        f"twin-{label}-design", rec.protocols, rec.trials, base, fields, candidates
    )
    rows = _run(design, out / label / "design", executor, progress)
    table = statistics_table(rows.to_dict("records"), size, rec.n)
    person = Moments(rec.stats, rec.offsets_mm)
    twins = [Moments({k: v[j] for k, v in table.items()}, rec.offsets_mm) for j in range(size)]
    success = person.names.index("success")
    e = est.estimate(fields, candidates, person, twins, success, n_boot=n_boot)
    fit = PersonFit(rec, base, base_name, e, {}, np.array([]), np.nan, 0, 0.0)
    at = np.array([[getattr(fit.profile(), f) for f in fields]])
    check = simulation_plan(f"twin-{label}", rec.protocols, rec.trials, base, fields, at)
    rows = _run(check, out / label / "twin", executor, progress, derived=True)
    twin_stats = {k: v[0] for k, v in statistics_table(rows.to_dict("records"), 1, rec.n).items()}
    twin_moments = Moments(twin_stats, rec.offsets_mm)(np.arange(rec.n)[None, :])[0]
    use = e.used & np.isfinite(twin_moments)
    d = e.target[use] - twin_moments[use]
    q_sim = float(np.sum(d * d / (2.0 * e.se[use] ** 2)))
    return dataclasses.replace(
        fit,
        twin_stats=twin_stats,
        twin_moments=twin_moments,
        q_simulated=q_sim,
        simulations=(size + 1) * rec.n,
        wall_time_s=time.perf_counter() - started,
    )


def people(folder: Folder, subject: str | None, population: bool) -> list[str]:
    """The persons to fit: all with ``population``, else the one the folder holds (or
    ``subject``); RecordingError when that is ambiguous."""
    found = folder.persons
    if subject is not None:
        if subject not in found:
            raise RecordingError(
                f"--subject: {subject!r} has no trials of {folder.condition!r} here "
                f"(these do: {', '.join(repr(p) for p in found)})"
            )
        return [subject]
    if population:
        if len(found) < 2:
            raise RecordingError(
                f"--population: the folder holds one person's trials ({found[0]!r}); "
                "a population needs two or more"
            )
        return found
    if len(found) > 1:
        raise RecordingError(
            f"the folder holds {len(found)} persons' trials ({', '.join(repr(p) for p in found)}):"
            " fit one with --subject, or all with --population"
        )
    return found


def open_folder(path: Path, condition: str | None) -> Folder:
    return read_folder(Path(path), condition)
