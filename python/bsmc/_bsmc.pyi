# Hand-written stubs of the Rust extension module bsmc._bsmc
# (crates/bsmc-py/src/, one module per type); checked with
# `python -m mypy.stubtest bsmc`.

import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union, final

import numpy as np
from numpy.typing import ArrayLike, NDArray
from typing_extensions import deprecated

_Scenario = Union[str, os.PathLike[str]]
_Overrides = Optional[Mapping[str, Union[bool, int, float, str]]]
_Columns = Dict[str, NDArray[np.float64]]

__all__ = [
    "COLUMNS",
    "Controller",
    "Identification",
    "Ladrc",
    "Pid",
    "ORDER_N_COLUMNS",
    "PERIOD_TOLERANCE",
    "Plant",
    "STEP_FIELDS",
    "StepOutput",
    "__version__",
    "_analyze",
    "_compare",
    "_controller_from_pickle",
    "_identify",
    "_rust_step_ns",
    "_simulate",
    "_sweep",
    "_test_panic",
    "_Tuner",
    "_tune_evaluate",
    "_write_mcap",
    "describe",
    "scenarios",
]

__version__: str
COLUMNS: Tuple[str, ...]
ORDER_N_COLUMNS: Tuple[str, ...]
STEP_FIELDS: Tuple[str, ...]
PERIOD_TOLERANCE: float

def scenarios() -> List[str]: ...
def describe(scenario: _Scenario) -> str: ...
@final
class StepOutput:
    @property
    def voltage(self) -> float: ...
    @property
    def v_desired(self) -> float: ...
    @property
    def v_unsaturated(self) -> float: ...
    @property
    def term_backstepping(self) -> float: ...
    @property
    def term_sliding_mode(self) -> float: ...
    @property
    def term_fwnn(self) -> float: ...
    @property
    def term_friction(self) -> float: ...
    @property
    def term_deadzone(self) -> float: ...
    @property
    def w1(self) -> float: ...
    @property
    def w2(self) -> float: ...
    @property
    def s(self) -> float: ...
    @property
    def friction_hat(self) -> float: ...
    @property
    def saturated(self) -> bool: ...
    @property
    def non_finite_input(self) -> bool: ...
    @property
    def numerical(self) -> bool: ...
    @property
    def drive_mismatch(self) -> bool: ...
    @property
    def timing(self) -> bool: ...
    @property
    def rejected(self) -> bool: ...
    def to_dict(self) -> Dict[str, Union[float, bool]]: ...

# Thread safety: a Controller or Plant may be shared between threads; each
# The baselines (bsmc_core::Pid, bsmc_core::Ladrc), orders 1 to 4.
@final
class Pid:
    def __new__(
        cls,
        dt_secs: float,
        v_max_volts: float,
        kp: float,
        ki: float,
        kd: float,
        derivative_filter_secs: float = 0.0,
        feed_forward_gain: Optional[float] = None,
        *,
        order: int = 2,
        fault_output: str = "hold",
    ) -> "Pid": ...
    def step(
        self,
        y: float,
        y_d: float,
        *derivatives: float,
        applied_volts: Optional[float] = None,
        known_accel: float = 0.0,
        timestamp: Optional[float] = None,
    ) -> StepOutput: ...
    def reset(self) -> None: ...
    @property
    def integral(self) -> float: ...
    @property
    def order(self) -> int: ...

@final
class Ladrc:
    def __new__(
        cls,
        dt_secs: float,
        v_max_volts: float,
        omega_c: float,
        omega_o: float,
        b0: float,
        *,
        order: int = 2,
        fault_output: str = "hold",
    ) -> "Ladrc": ...
    def step(
        self,
        y: float,
        y_d: float,
        *derivatives: float,
        applied_volts: Optional[float] = None,
        known_accel: float = 0.0,
        timestamp: Optional[float] = None,
    ) -> StepOutput: ...
    def reset(self) -> None: ...
    @property
    def estimates(self) -> List[float]: ...
    @property
    def order(self) -> int: ...

# method holds an internal lock for its whole call, so concurrent calls run
# one after another (never "Already borrowed"); waiting releases the GIL.
@final
class Controller:
    # (preset, scenario) or (scenario, preset): a preset is one of five names
    def __new__(
        cls,
        preset: _Scenario = "bsdfc",
        scenario: Optional[_Scenario] = None,
        *,
        q0_rad: Optional[float] = None,
        overrides: _Overrides = None,
    ) -> Controller: ...
    def step(
        self,
        y: float,
        y_d: float,
        y_d_dot: Optional[float] = None,
        y_d_ddot: Optional[float] = None,
        *higher: float,
        applied_volts: Optional[float] = None,
        known_accel: float = 0.0,
        timestamp: Optional[float] = None,
    ) -> StepOutput: ...
    def step_many(
        self,
        y: ArrayLike,
        y_d: ArrayLike,
        y_d_dot: Optional[ArrayLike] = None,
        y_d_ddot: Optional[ArrayLike] = None,
        y_d_higher: Optional[Sequence[ArrayLike]] = None,
    ) -> Dict[str, NDArray[Any]]: ...
    def reset(self) -> None: ...
    @property
    def estimates(self) -> Dict[str, float]: ...
    @property
    def order(self) -> int: ...
    def export_state(self) -> NDArray[np.float64]: ...
    def import_state(self, state: ArrayLike) -> None: ...
    def warm_start(self, state: ArrayLike) -> None: ...
    def __reduce__(self) -> Tuple[Any, Tuple[str, str, NDArray[np.float64]]]: ...
    def __setstate__(self, state: ArrayLike) -> None: ...
    @property
    def preset(self) -> str: ...
    @property
    def scenario(self) -> str: ...
    @property
    def dt_secs(self) -> float: ...
    @property
    def v_max_volts(self) -> float: ...
    @property
    def q0_rad(self) -> float: ...
    # Deprecated names (a DeprecationWarning at run time; removed in the next
    # release). The constructor's deprecated keywords gains= and q0= are not
    # declared, so a type checker flags them.
    @property
    @deprecated("use Controller.dt_secs")
    def dt(self) -> float: ...
    @property
    @deprecated("use Controller.v_max_volts")
    def v_max(self) -> float: ...
    @property
    @deprecated("use Controller.q0_rad")
    def q0(self) -> float: ...

@final
class Plant:
    def __new__(
        cls,
        scenario: _Scenario = "paper-sim",
        *,
        q0_rad: Optional[float] = None,
        overrides: _Overrides = None,
    ) -> Plant: ...
    def step(self, voltage: float) -> float: ...
    def measure(self) -> float: ...
    def reference_at(self, t: float) -> Tuple[float, ...]: ...
    def disturbance_at(self, t: float) -> float: ...
    def reset(self) -> None: ...
    @property
    def state(self) -> Tuple[float, float, float]: ...
    @property
    def full_state(self) -> Dict[str, float]: ...
    @property
    def order(self) -> int: ...
    @property
    def time_secs(self) -> float: ...
    @property
    def steps(self) -> int: ...
    @property
    def friction_torque_nm(self) -> float: ...
    @property
    def mass_kg(self) -> float: ...
    @property
    def dt_secs(self) -> float: ...
    @property
    def q0_rad(self) -> float: ...
    @property
    def scenario(self) -> str: ...
    @property
    def params(self) -> Dict[str, Union[float, bool]]: ...
    # Deprecated names (a DeprecationWarning at run time; removed in the next release).
    @property
    @deprecated("use Plant.time_secs")
    def time(self) -> float: ...
    @property
    @deprecated("use Plant.friction_torque_nm")
    def friction(self) -> float: ...
    @property
    @deprecated("use Plant.mass_kg")
    def mass(self) -> float: ...
    @property
    @deprecated("use Plant.dt_secs")
    def dt(self) -> float: ...
    @property
    @deprecated("use Plant.q0_rad")
    def q0(self) -> float: ...

def _simulate(
    scenario: _Scenario,
    preset: str,
    t_end: Optional[float] = None,
    overrides: _Overrides = None,
    record: bool = True,
) -> Tuple[str, Optional[_Columns]]: ...
def _analyze(
    scenario: _Scenario,
    preset: str,
    overrides: _Overrides = None,
) -> str: ...
def _compare(
    scenario: _Scenario,
    presets: Optional[Sequence[str]] = None,
    t_end: Optional[float] = None,
    overrides: _Overrides = None,
) -> str: ...
def _sweep(
    runs: Sequence[Tuple[_Scenario, str, Optional[float], _Overrides]],
    record: bool = False,
) -> List[Tuple[str, Optional[_Columns]]]: ...
def _rust_step_ns(
    scenario: _Scenario = "paper-sim", preset: str = "bsdfc", repeats: int = 20
) -> List[float]: ...
def _write_mcap(
    path: Union[str, os.PathLike[str]],
    columns: Mapping[str, ArrayLike],
    metrics_json: str,
    scenario: _Scenario,
    preset: str,
    t_end: Optional[float] = None,
    overrides: _Overrides = None,
    start_secs: Optional[float] = None,
    encoding: str = "protobuf",
) -> None: ...
def _test_panic(parallel: bool = False) -> None: ...
def _controller_from_pickle(
    preset: str, scenario_toml: str, state: ArrayLike
) -> Controller: ...

@final
class Identification:
    @property
    def parameters(self) -> Tuple[str, ...]: ...
    @property
    def estimates(self) -> Dict[str, float]: ...
    @property
    def std_errors(self) -> Dict[str, float]: ...
    @property
    def covariance(self) -> NDArray[np.float64]: ...
    @property
    def physical(self) -> Dict[str, float]: ...
    @property
    def inertia(self) -> float: ...
    @property
    def condition_number(self) -> float: ...
    @property
    def windows_used(self) -> int: ...
    @property
    def residual_rms(self) -> float: ...
    @property
    def angle_noise_rad(self) -> float: ...
    @property
    def runs(self) -> List[Dict[str, Union[str, int, float]]]: ...
    def windows(self) -> _Columns: ...
    def report(self) -> str: ...
    def to_json(self) -> str: ...
    def to_toml(
        self,
        path: Optional[Union[str, os.PathLike[str]]] = None,
        scenario: Optional[_Scenario] = None,
    ) -> str: ...

def _identify(
    runs: Sequence[Any],
    columns: Tuple[str, str, str],
    half_width: float,
    gravity: bool,
    scenario: Optional[_Scenario] = None,
    overrides: _Overrides = None,
    inertia: Optional[float] = None,
    min_speed: Optional[float] = None,
) -> Identification: ...

@final
class _Tuner:
    def __new__(
        cls,
        scenario: _Scenario,
        preset: str,
        overrides: _Overrides,
        evaluations: int,
        seed: int,
        objective: str,
        chatter_weight: float,
        params: Optional[Sequence[Tuple[str, float, float]]],
        max_radius: float,
        chatter_budget: float,
        population: Optional[int],
        t_end: Optional[float],
        robust: int,
    ) -> "_Tuner": ...
    def ask_jobs(self) -> Optional[List[str]]: ...
    def evaluate_here(self) -> List[str]: ...
    def tell(self, results: List[str]) -> None: ...
    def summary_json(self, interrupted: bool) -> str: ...
    def tuned_toml(self, interrupted: bool) -> str: ...

def _tune_evaluate(job: str) -> str: ...
