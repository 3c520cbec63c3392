"""Closed-loop runs: :func:`simulate`, :func:`compare`, :func:`sweep` and the
:class:`Run` and :class:`RunSpec` they use.

The loops run in Rust (``bsmc._bsmc``) with the GIL released; this module
only shapes their results into numpy arrays and dicts.
"""

from __future__ import annotations

import json
import os
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import (
    TYPE_CHECKING,
    Any,
    Dict,
    Iterable,
    List,
    Mapping,
    Optional,
    Sequence,
    Tuple,
    Union,
)

import numpy as np
from numpy.typing import NDArray

from bsmc import _bsmc
from bsmc._errors import ConfigError

__all__ = [
    "Run",
    "RunSpec",
    "simulate",
    "compare",
    "sweep",
    "analyze",
    "OverrideValue",
    "ScenarioArg",
]

#: A value in ``overrides``: bool, int or float; a str is parsed like the
#: value of the CLI's ``--set KEY=VALUE`` (``"lugre"``, ``"rule"``, ``"30"``).
OverrideValue = Union[bool, int, float, str]
#: A shipped scenario name (see :func:`bsmc.scenarios`) or a path to a TOML file.
ScenarioArg = Union[str, "os.PathLike[str]"]

FloatArray = NDArray[np.float64]


class Run:
    """One closed-loop run: the metrics and, when recorded, one numpy array
    per control instant for every column of ``bsmc.COLUMNS`` (and, for the
    order-n plants, of their own ``bsmc.ORDER_N_COLUMNS``).

    Attributes:
        metrics: the same keys and values as ``bsmc run --json``. A run
            that is not scored says so: ``metrics["window"]`` is ``"full"``,
            ``"cut-short"`` (diverged inside the metrics window),
            ``"diverged-before"`` or ``"empty"``; in the last two the window
            metrics (``rms_error_rad``, ``max_error_rad``,
            ``voltage_chatter_volts``, ``rms_voltage_volts``,
            ``deadzone_error_rms_volts``, ``saturation_fraction``) are
            ``None``, never 0. ``metrics["lost_tracking"]`` (MODEL.md
            section 10): the RMS error above half the reference's RMS about
            ``q0``, more than 1 % of the samples saturated (outside 0.5 s
            after each disturbance event), or diverged; ``None`` without a
            window. Rank only runs with ``window == "full"``.
        spec: the :class:`RunSpec` the run was made from (``None`` for a
            ``Run`` built by hand).
        t, y, y_d, ...: float64 arrays of equal length, one entry per control
            instant (SI units: rad, rad/s, V, Nm); flags (``saturated``,
            ``fault``) are 0.0 or 1.0.

    A ``Run`` pickles (it crosses process boundaries in :func:`sweep`).
    """

    metrics: Dict[str, Any]
    spec: Optional[RunSpec]
    #: Time (s).
    t: FloatArray
    #: Measured angle (rad).
    y: FloatArray
    #: Reference (rad).
    y_d: FloatArray
    #: Tracking error y - y_d (rad).
    e: FloatArray
    #: True angle (rad).
    q: FloatArray
    #: True velocity (rad/s).
    v: FloatArray
    #: True bristle deflection (rad).
    z: FloatArray
    #: Applied (saturated) controller voltage (V).
    voltage: FloatArray
    #: Desired deadzone output V_d (V).
    v_d: FloatArray
    #: Voltage before saturation (V).
    v_unsat: FloatArray
    #: Deadzone output D(V) of the controller voltage (V).
    d_v: FloatArray
    #: Disturbance voltage (V).
    v_dist: FloatArray
    #: True friction torque (Nm).
    friction: FloatArray
    #: Estimated friction torque (Nm).
    friction_hat: FloatArray
    #: Observer angle (rad).
    x1_hat: FloatArray
    #: Observer velocity (rad/s).
    x2_hat: FloatArray
    #: Surface w2 (rad/s).
    w2: FloatArray
    #: Sliding surface s.
    s: FloatArray
    #: ||theta2||.
    theta2_norm: FloatArray
    #: mr_hat.
    mr: FloatArray
    #: ml_hat.
    ml: FloatArray
    #: dmr_hat (V).
    dmr: FloatArray
    #: dml_hat (V).
    dml: FloatArray
    #: sigma0_hat.
    sigma0: FloatArray
    #: sigma3_hat.
    sigma3: FloatArray
    #: sigma4_hat.
    sigma4: FloatArray
    #: alpha_hat.
    alpha: FloatArray
    #: z_hat (rad).
    z_hat: FloatArray
    #: Backstepping share of the voltage (V).
    term_backstepping: FloatArray
    #: Sliding-mode share (V).
    term_sliding_mode: FloatArray
    #: FWNN share (V).
    term_fwnn: FloatArray
    #: Friction-compensation share (V).
    term_friction: FloatArray
    #: Deadzone-inverse share (V).
    term_deadzone: FloatArray
    #: 1 if the voltage saturated.
    saturated: FloatArray
    #: 1 if the step was rejected (fault).
    fault: FloatArray
    # The order-n plants' own columns (``bsmc.ORDER_N_COLUMNS``), present
    # only in their runs: ``motor-link`` records x3_hat, w3, current and
    # theta3_norm; ``flexible-joint`` x3_hat, x4_hat, w3, w4, q_drive,
    # v_drive and theta4_norm.
    #: Observer state 3, in the controller's coordinates (docs/MODEL.md 9.13).
    x3_hat: FloatArray
    #: Observer state 4 (flexible-joint).
    x4_hat: FloatArray
    #: Error surface w3 = x3_hat - lam2.
    w3: FloatArray
    #: Error surface w4 = x4_hat - lam3 (flexible-joint).
    w4: FloatArray
    #: True armature current (A, motor-link).
    current: FloatArray
    #: True drive angle q2 (rad, flexible-joint).
    q_drive: FloatArray
    #: True drive velocity q2' (rad/s, flexible-joint).
    v_drive: FloatArray
    #: Norm of the channel-3 FWNN weights (motor-link).
    theta3_norm: FloatArray
    #: Norm of the channel-4 FWNN weights (flexible-joint).
    theta4_norm: FloatArray

    def __init__(
        self,
        metrics: Mapping[str, Any],
        columns: Optional[Mapping[str, FloatArray]] = None,
        spec: Optional[RunSpec] = None,
    ) -> None:
        """A run from its metrics and (optionally) its columns and spec."""
        self.metrics = dict(metrics)
        self.spec = spec
        self._columns: Tuple[str, ...] = ()
        if columns is not None:
            names = []
            for name in _bsmc.COLUMNS:
                if name not in columns:
                    raise ValueError(f"columns: missing {name!r}")
                setattr(self, name, np.asarray(columns[name], dtype=np.float64))
                names.append(name)
            # an order-n run's own columns, when it has them, in its order
            for name in columns:
                if name in _bsmc.ORDER_N_COLUMNS:
                    setattr(self, name, np.asarray(columns[name], dtype=np.float64))
                    names.append(name)
            self._columns = tuple(names)

    if not TYPE_CHECKING:

        def __getattr__(self, name: str) -> Any:
            # only reached for attributes that are not set
            if name in _bsmc.COLUMNS:
                raise AttributeError(
                    f"this Run has no column {name!r}: it was made without a "
                    "recording (sweep(..., record=False))"
                )
            if name in _bsmc.ORDER_N_COLUMNS:
                raise AttributeError(
                    f"this Run has no column {name!r}: only the order-n plants "
                    "record it (motor-link: x3_hat, w3, current, theta3_norm; "
                    "flexible-joint: x3_hat, x4_hat, w3, w4, q_drive, v_drive, theta4_norm)"
                )
            raise AttributeError(f"'Run' object has no attribute {name!r}")

    @property
    def columns(self) -> Tuple[str, ...]:
        """The recorded column names (empty without a recording)."""
        return self._columns

    @property
    def recorded(self) -> bool:
        """True if the run carries its per-instant columns."""
        return bool(self._columns)

    def column(self, name: str) -> FloatArray:
        """A column by name (KeyError if there is no such column)."""
        if name not in self._columns:
            raise KeyError(name)
        arr: FloatArray = getattr(self, name)
        return arr

    def to_dict(self) -> Dict[str, FloatArray]:
        """The columns as a dict of arrays (for ``pandas.DataFrame(run.to_dict())``)."""
        return {name: self.column(name) for name in self._columns}

    def to_mcap(
        self,
        path: Union[str, "os.PathLike[str]"],
        *,
        start_secs: Optional[float] = None,
        encoding: str = "protobuf",
    ) -> None:
        """Writes the run as an MCAP file, the same records and metadata as
        ``bsmc run --mcap`` writes (the ``bsmc-log`` format: one channel per
        record kind, ``/bsmc/reference``, ``/bsmc/measurement``,
        ``/bsmc/control``, ``/bsmc/estimates``, ``/bsmc/plant``, and the
        ``bsmc.run``, ``bsmc.config`` and ``bsmc.summary`` metadata
        records); Foxglove opens it, the ``mcap`` package reads it (with
        ``mcap-protobuf-support``'s decoder for the default encoding). The
        recording has no ``theta1_norm``, so that field is absent; the
        reference derivatives come from the scenario.

        ``encoding`` is ``"protobuf"`` (the default: protobuf messages with
        ``FileDescriptorSet`` schemas) or ``"json"`` (JSON messages with JSON
        Schemas, a non-finite value written as ``null``), as
        ``bsmc run --log-encoding``.

        Each message's log time is the log's start plus the control instant
        ``t``, in ns since the UNIX epoch. ``start_secs`` is that start as a
        UNIX time in seconds; ``None`` (the default) is the wall clock when
        the file is written, ``0`` makes the log time the simulated time, and
        any fixed value makes identical runs write byte-identical files. The start
        is recorded in ``bsmc.run`` as ``log_start_ns``.

        The file is written to ``.NAME.partial`` beside ``path`` and renamed
        onto ``path`` only when complete: until then, and after any failure,
        ``path`` keeps its old content (the temporary is removed on failure).
        While one writer holds the temporary, a second ``to_mcap`` (or
        ``bsmc run --mcap``) to the same path fails; a temporary left by a
        killed process is named in the error (``bsmc recover`` it or remove
        it).

        Raises:
            BsmcError: the run has no recording or no spec, or writing failed
                (the message names the path and keeps the OS error), or
                another writer holds ``path``'s temporary.
        """
        from bsmc._errors import BsmcError

        if not self._columns:
            raise BsmcError("to_mcap needs a recorded run (sweep(..., record=True))")
        if self.spec is None:
            raise BsmcError("to_mcap needs the run's spec (the scenario it was made from)")
        spec = self.spec
        _bsmc._write_mcap(
            path,
            self.to_dict(),
            json.dumps(self.metrics),
            spec.scenario,
            spec.preset,
            spec.t_end,
            spec.overrides,
            start_secs,
            encoding,
        )

    def __len__(self) -> int:
        """Number of recorded control instants."""
        return len(self.t) if self._columns else 0

    def __repr__(self) -> str:
        m = self.metrics
        return (
            f"Run(scenario={m.get('scenario')!r}, preset={m.get('preset')!r}, "
            f"steps={m.get('steps')}, rms_error_rad={m.get('rms_error_rad')!r}, "
            f"recorded={self.recorded})"
        )


@dataclass(frozen=True)
class RunSpec:
    """One run of a :func:`sweep`: the arguments of :func:`simulate`.

    Plain data, so it pickles (executors send it to their workers).
    """

    scenario: ScenarioArg = "paper-sim"
    preset: str = "bsdfc"
    t_end: Optional[float] = None
    overrides: Optional[Mapping[str, OverrideValue]] = None


def _run(result: Tuple[str, Optional[Dict[str, FloatArray]]], spec: RunSpec) -> Run:
    metrics_json, columns = result
    return Run(json.loads(metrics_json), columns, spec)


def simulate(
    scenario: ScenarioArg,
    preset: str = "bsdfc",
    *,
    t_end: Optional[float] = None,
    overrides: Optional[Mapping[str, OverrideValue]] = None,
) -> Run:
    """Runs one closed loop (controller, zero-order hold, plant) in Rust.

    Args:
        scenario: a shipped scenario name (``bsmc.scenarios()``) or a path to
            a scenario TOML file.
        preset: ``"bc"``, ``"bsc"``, ``"bsdc"``, ``"bdfc"`` or ``"bsdfc"``,
            or a baseline: ``"pid"`` or ``"ladrc"`` (their gains in the
            scenario's ``[baseline]`` table, docs/TUNE.md; a baseline
            estimates nothing, so its estimate columns are 0 and an order-n
            plant's observer columns NaN; :meth:`Run.to_mcap` logs its own
            configuration in ``bsmc.config``).
        t_end: simulated duration (s), replacing the scenario's.
        overrides: dotted keys as for the CLI's ``--set``
            (``{"gains.c1": 30.0}``).

    Returns:
        a :class:`Run` with every column and ``metrics`` equal to what
        ``bsmc run --scenario S --preset P --json`` prints.

    Raises:
        ConfigError: unknown scenario, preset or key, or a bad value, or a
            run over its budget (10,000,000 control steps, 400,000,000 plant
            sub-steps, 2^28 recorded values), before anything runs.
        MemoryError: the recording could not be allocated.
        KeyboardInterrupt: Ctrl-C, within 0.2 s (the run is cancelled).
        TypeError: an argument of the wrong type.
    """
    spec = RunSpec(scenario, preset, t_end, overrides)
    return _run(_bsmc._simulate(scenario, preset, t_end, overrides, True), spec)


def compare(
    scenario: ScenarioArg,
    presets: Optional[Sequence[str]] = None,
    *,
    t_end: Optional[float] = None,
    overrides: Optional[Mapping[str, OverrideValue]] = None,
) -> Dict[str, Any]:
    """Runs several presets on one scenario, in parallel in Rust.

    Args:
        scenario: a shipped scenario name or a path to a TOML file.
        presets: preset names, baselines (``"pid"``, ``"ladrc"``)
            included (default: the paper's five, in its order).
        t_end, overrides: as for :func:`simulate`.

    Returns:
        ``{"scenario": name, "results": [metrics, ...]}``, the same as
        ``bsmc compare --json`` prints.
    """
    if isinstance(presets, str):
        raise TypeError("presets must be a sequence of preset names, not a str")
    return dict(
        json.loads(
            _bsmc._compare(
                scenario, None if presets is None else list(presets), t_end, overrides
            )
        )
    )


def analyze(
    scenario: ScenarioArg = "paper-sim",
    preset: str = "bsdfc",
    *,
    overrides: Optional[Mapping[str, OverrideValue]] = None,
) -> Dict[str, Any]:
    """Will these gains be stable at this sample period? Answered from the
    linearised sampled loop, before any run (no simulation).

    Args:
        scenario: a shipped scenario name or a path to a TOML file (its
            gains, rates and sample period are analysed).
        preset: ``"bc"``, ``"bsc"``, ``"bsdc"``, ``"bdfc"`` or ``"bsdfc"``,
            or a baseline, ``"pid"`` or ``"ladrc"``: then the dict of
            ``bsmc analyze -p pid --json`` (``spectral_radius``, ``verdict``,
            ``eigenvalues``, ``drive_gain``, ``true_plant_radius``,
            ``summary``: the baseline's linear loop on the joint while it
            moves, docs/TUNE.md).
        overrides: dotted keys as for ``--set``, e.g.
            ``{"controller.dt_secs": 0.004}``.

    Returns:
        The same dict ``bsmc analyze --json`` prints: ``spectral_radius``,
        ``verdict`` (``"stable"``, ``"marginal"`` or ``"unstable"``),
        ``eigenvalues``, ``fastest_eigenvalue``, the damping scale in use and by
        the rule, ``literal_damping_radius`` (with ``d2 = 1``), ``margins``
        (largest stable sample period, damping scale and FWNN rate),
        ``first_to_break`` and a one-line ``summary``; for an order-n plant
        also ``radius_by_powers`` (the radius by a second method, the growth
        of ``||J^k||``) and ``jacobian_norm`` (``None`` for the paper's link);
        for every plant ``noise_gain``: RMS voltage, chatter and tracking error
        per RMS radian of white noise on ``y`` and what they predict for the
        scenario's ``[sensor]`` (``None`` unless the loop is stable).

    Raises:
        ConfigError: unknown scenario, preset or key, or a bad value.
    """
    return dict(json.loads(_bsmc._analyze(scenario, preset, overrides)))


RunLike = Union[RunSpec, Mapping[str, Any]]


def _spec(run: RunLike) -> RunSpec:
    if isinstance(run, RunSpec):
        return run
    if isinstance(run, Mapping):
        try:
            return RunSpec(**run)
        except TypeError as e:
            raise TypeError(
                f"a run must be a RunSpec or a mapping with keys scenario, preset, t_end, overrides: {e}"
            ) from None
    raise TypeError(f"a run must be a RunSpec or a mapping, got {type(run).__name__}")


def _simulate_spec(spec: RunSpec, record: bool) -> Run:
    """Worker side of :func:`sweep` with an executor (module level: pickles by name)."""
    return _run(
        _bsmc._simulate(spec.scenario, spec.preset, spec.t_end, spec.overrides, record), spec
    )


def sweep(
    runs: Iterable[RunLike],
    *,
    executor: Optional[Executor] = None,
    record: bool = False,
) -> List[Run]:
    """Many closed-loop runs at once.

    Without ``executor`` the runs go to a Rust thread pool (rayon, one thread
    per core) with the GIL released. With any
    :class:`concurrent.futures.Executor` (a ``ProcessPoolExecutor``, a
    ``dask.distributed`` client's ``get_executor()``, ...) each run is
    submitted to it instead; the arguments (:class:`RunSpec`) and results
    (:class:`Run`) pickle. The results are the same either way.

    Args:
        runs: :class:`RunSpec` objects, or mappings with the same keys
            (``{"scenario": "paper-sim", "overrides": {"gains.c1": 30.0}}``).
        executor: where to run them (default: in-process, in parallel).
        record: keep every run's columns (memory: 280 bytes per control
            step, about 2.8 MB per 20 s run at 2 ms; held once: each run's
            columns move from Rust into its numpy arrays without a copy).

    Returns:
        one :class:`Run` per spec, in order.

    Raises:
        ConfigError: a run's configuration is bad, or over its budget (at
            most 10,000,000 control steps, 400,000,000 plant sub-steps, and
            2^28 recorded values): every run is checked before any runs, and
            the first bad one, in order, is named by its index, scenario and
            preset (``runs[3] (scenario "paper-sim", preset "bsdfc"): ...``).
            With an ``executor`` the runs not yet started are cancelled
            (``Future.cancel()``; a run already running on a worker finishes
            there, its result discarded), and any other exception a run
            raises there propagates unchanged (from Python 3.11 with a note
            naming ``runs[i]``).
        MemoryError: a recording could not be allocated (the other runs are
            cancelled; names ``runs[i]``).
        KeyboardInterrupt: Ctrl-C, raised within 0.2 s; the runs still going
            are cancelled.
        TypeError: a run that is neither a RunSpec nor a mapping.
    """
    specs = [_spec(r) for r in runs]
    if executor is None:
        results = _bsmc._sweep(
            [(s.scenario, s.preset, s.t_end, s.overrides) for s in specs], record
        )
        return [_run(r, s) for r, s in zip(results, specs)]
    futures = [executor.submit(_simulate_spec, s, record) for s in specs]
    out = []
    for i, (f, s) in enumerate(zip(futures, specs)):
        try:
            out.append(f.result())
        except BaseException as e:
            # the first failing run (in order) stops the sweep: the runs not
            # yet started are cancelled, and the error says which run it was
            for g in futures[i + 1 :]:
                g.cancel()
            where = f"runs[{i}] (scenario {str(s.scenario)!r}, preset {s.preset!r})"
            if isinstance(e, ConfigError):
                raise ConfigError(f"{where}: {e}", e.key) from e
            if isinstance(e, KeyboardInterrupt):
                raise  # Ctrl-C while waiting is the caller's, not the run's
            if hasattr(e, "add_note"):  # Python >= 3.11; the exception itself is kept
                e.add_note(f"bsmc.sweep: raised by {where}")
            raise
    return out
