"""bsmc: the adaptive output-feedback backstepping sliding-mode controller of
Han & Lee (IJCAS 2013) and a simulator of its Scorbot link, from Python.

The controller and the simulator are Rust (the ``bsmc-core`` and
``bsmc-sim`` crates); this package is a thin, typed shell over them:

* :func:`scenarios` - the shipped scenario names.
* :class:`Controller` - the controller, one ``step(y, y_d, y_d_dot, y_d_ddot)``
  per sample period ``dt_secs``, for your own plant (in numpy, or real
  hardware); ``Controller(preset, scenario)`` is configured as
  :func:`simulate` configures it, the scenario's operating point
  ``q0_rad`` included.
* :class:`Plant` - the simulated link, one ``step(voltage)`` per period.
* :func:`simulate` - a whole closed loop in Rust, as a :class:`Run` of numpy
  arrays and metrics (the same as ``bsmc run --json``).
* :func:`analyze` - will these gains be stable at this sample period?
  (the linearised sampled loop, no simulation; ``bsmc analyze --json``).
* :func:`identify` - the plant's gain, friction, gravity and deadzone
  estimated from recorded runs (CSV, MCAP logs or arrays), with standard
  errors, as an :class:`Identification` that writes a scenario TOML
  (``bsmc identify``).
* :func:`tune` - a preset's gains searched (CMA-ES, every candidate
  screened by the analysis) for the lowest tracking error, as a
  :class:`TuneResult` with the tuned scenario's TOML (``bsmc tune``); the
  evaluations on any ``concurrent.futures.Executor``.
* :func:`compare` and :func:`sweep` - many runs at once, in parallel in Rust
  with the GIL released, or on any ``concurrent.futures.Executor``.

Errors: :class:`BsmcError` is the base of bsmc's own exceptions;
:class:`ConfigError` (also a ``ValueError``) is raised for bad configuration
and names the key; arguments of the wrong type raise ``TypeError``.

Example::

    import bsmc
    run = bsmc.simulate("paper-sim", "bsdfc", t_end=5.0)
    print(run.metrics["rms_error_rad"], run.e.max())

    ctl = bsmc.Controller("bsdfc", "paper-sim", overrides={"gains.c1": 30.0})
    plant = bsmc.Plant("paper-sim")
    y = plant.measure()
    for k in range(1000):
        y_d, y_d_dot, y_d_ddot = plant.reference_at(plant.time_secs)
        y = plant.step(ctl.step(y, y_d, y_d_dot, y_d_ddot).voltage)
"""

from bsmc._bsmc import (
    COLUMNS,
    ORDER_N_COLUMNS,
    PERIOD_TOLERANCE,
    STEP_FIELDS,
    Controller,
    Ladrc,
    Pid,
    Plant,
    StepOutput,
    __version__,
    describe,
    scenarios,
)
from bsmc._errors import BsmcError, ConfigError
from bsmc._identify import Identification, RunArg, identify
from bsmc._tune import TuneResult, tune, tune_evaluate
from bsmc._api import (
    OverrideValue,
    Run,
    RunSpec,
    ScenarioArg,
    analyze,
    compare,
    simulate,
    sweep,
)

__all__ = [
    "__version__",
    "COLUMNS",
    "ORDER_N_COLUMNS",
    "PERIOD_TOLERANCE",
    "STEP_FIELDS",
    "BsmcError",
    "ConfigError",
    "Controller",
    "Identification",
    "Ladrc",
    "OverrideValue",
    "Pid",
    "Plant",
    "Run",
    "RunArg",
    "RunSpec",
    "ScenarioArg",
    "StepOutput",
    "TuneResult",
    "analyze",
    "compare",
    "describe",
    "identify",
    "scenarios",
    "simulate",
    "sweep",
    "tune",
    "tune_evaluate",
]
