"""``bsmc.tune``: a preset's gains searched by CMA-ES (``bsmc tune``)."""

from __future__ import annotations

import json
from concurrent.futures import Executor
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple, Union

from bsmc import _bsmc
from bsmc._api import OverrideValue, ScenarioArg


def tune_evaluate(job: str) -> str:
    """Evaluates one candidate of a search (a job of ``bsmc.tune``).

    Module level, so it pickles by name: an executor's workers (threads,
    processes, a dask cluster) call it with the job text and return the
    evaluation text. Pure: the same job gives the same answer anywhere.
    """
    return _bsmc._tune_evaluate(job)


@dataclass(frozen=True)
class TuneResult:
    """What :func:`tune` found.

    Attributes:
        summary: the search's summary, the object ``bsmc tune --json``
            prints: ``shipped`` and ``tuned`` (``rms_error_rad``,
            ``max_error_rad``, ``chatter_volts``, ``radius``,
            ``predicted_chatter_volts``; ``None`` if rejected), ``keys``
            (each tuned key's ``shipped`` and ``tuned`` value and its
            ``range``), the rejection counts, ``best_index``,
            ``best_score`` (relative to the shipped gains), ``converged``.
        toml: the tuned scenario, the bytes ``bsmc tune --out`` writes for
            the same inputs and seed.
        interrupted: the search was stopped by Ctrl-C (``toml`` holds the
            best so far).
    """

    summary: Dict[str, Any]
    toml: str
    interrupted: bool

    @property
    def tuned(self) -> Dict[str, float]:
        """The tuned keys and their values."""
        return {k["key"]: k["tuned"] for k in self.summary["keys"]}

    def write(self, path: Union[str, "PathLike[str]"]) -> None:
        """Writes the tuned scenario to ``path`` (``bsmc run -s PATH`` takes it)."""
        Path(path).write_text(self.toml, encoding="utf-8")


def tune(
    scenario: ScenarioArg,
    preset: str = "bsdfc",
    *,
    evaluations: int = 300,
    seed: int = 1,
    objective: str = "rms",
    chatter_weight: float = 1.0,
    params: Optional[Sequence[Tuple[str, float, float]]] = None,
    max_radius: float = 0.999,
    chatter_budget: float = 0.5,
    population: Optional[int] = None,
    t_end: Optional[float] = None,
    robust: int = 0,
    overrides: Optional[Mapping[str, OverrideValue]] = None,
    executor: Optional[Executor] = None,
) -> TuneResult:
    """Searches a preset's gains for the lowest tracking error (``bsmc tune``).

    CMA-ES over the preset's tunable gains (docs/TUNE.md lists them and
    their ranges); every candidate is screened by the sampled-loop analysis
    (spectral radius at most ``max_radius``, predicted chatter for the
    scenario's sensor at most ``chatter_budget`` volts) before it is
    simulated, and a run that loses tracking is rejected. The first
    evaluation is the scenario's own gains, so the result is never worse.

    Without ``executor`` each generation's evaluations run on a Rust thread
    pool with the GIL released. With any :class:`concurrent.futures.Executor`
    (a ``ThreadPoolExecutor``, a ``ProcessPoolExecutor``, a dask
    ``Client.get_executor()``) they are mapped over it with
    :func:`tune_evaluate`. Either way the result is the CLI's for the same
    seed, byte for byte.

    Args:
        scenario: a shipped scenario name or a TOML path.
        preset: bc, bsc, bsdc, bdfc or bsdfc, or a baseline: pid or ladrc.
        evaluations: closed-loop evaluations, the scenario's own gains included.
        seed: the optimizer's seed.
        objective: ``"rms"``, ``"max"`` or ``"rms+chatter"``.
        chatter_weight: the chatter's weight in ``"rms+chatter"``.
        params: ``(key, lo, hi)`` per gain to search instead of the preset's
            list (log scale when ``lo > 0``).
        max_radius: the largest spectral radius accepted.
        chatter_budget: the largest predicted chatter accepted (V).
        population: CMA-ES population (default ``4 + 3 ln d``).
        t_end: each evaluation's simulated duration (s).
        robust: also run every candidate on this many perturbed plants
            (inertia and payload +/- 20 %, friction +/- 50 %, deadzone +/- 30
            %, the controller's model kept) and score the worst case.
        overrides: scenario keys set before tuning (``{"gains.c1": 30.0}``).
        executor: where to run the evaluations.

    Returns:
        a :class:`TuneResult`.

    Raises:
        ConfigError: a bad scenario, preset, key, range or option.
        KeyboardInterrupt: Ctrl-C before the first evaluation finished
            (after it, the search stops and returns the best so far with
            ``interrupted=True``).
    """
    t = _bsmc._Tuner(
        scenario,
        preset,
        overrides,
        evaluations,
        seed,
        objective,
        chatter_weight,
        None if params is None else [(str(k), float(lo), float(hi)) for k, lo, hi in params],
        max_radius,
        chatter_budget,
        population,
        t_end,
        robust,
    )
    interrupted = False
    try:
        while True:
            jobs = t.ask_jobs()
            if jobs is None:
                break
            if executor is None:
                results = t.evaluate_here()
            else:
                results = list(executor.map(tune_evaluate, jobs))
            t.tell(results)
    except KeyboardInterrupt:
        # what was told is kept: nothing told, nothing to keep
        if json.loads(t.summary_json(True))["evaluations"] == 0:
            raise
        interrupted = True
    summary = json.loads(t.summary_json(interrupted))
    return TuneResult(summary=summary, toml=t.tuned_toml(interrupted), interrupted=interrupted)
