"""``bsmc.identify``: the plant's model estimated from recorded runs (the
Python face of ``bsmc identify``; docs/IDENTIFY.md)."""

from __future__ import annotations

import os
from typing import Any, Mapping, Optional, Sequence, Tuple, Union

from bsmc import _bsmc
from bsmc._bsmc import Identification

__all__ = ["Identification", "RunArg", "identify"]

#: One recorded run: a path to a CSV file or a bsmc MCAP log (``.mcap``), a
#: ``(t, volts, y)`` tuple of 1-D arrays, or a :class:`bsmc.Run` recorded by
#: :func:`bsmc.simulate` (its ``t``, ``voltage`` and ``y``).
RunArg = Union[str, "os.PathLike[str]", Tuple[Any, Any, Any], Any]


def identify(
    runs: Union[RunArg, Sequence[RunArg]],
    *,
    scenario: Optional[Union[str, "os.PathLike[str]"]] = None,
    overrides: Optional[Mapping[str, Union[bool, int, float, str]]] = None,
    inertia: Optional[float] = None,
    time_column: str = "t",
    voltage_column: str = "voltage",
    angle_column: str = "y",
    half_width: float = 0.1,
    gravity: bool = True,
    min_speed: Optional[float] = None,
) -> Identification:
    """Estimates the link's model from recorded runs, by least squares with
    standard errors: in acceleration units,
    ``q'' = b_r max(V - d_r, 0) + b_l min(V - d_l, 0) - a_g cos q - a_c sgn q' - a_v q'``
    (input gain ``b_u = (b_r + b_l)/2``, Coulomb ``a_c = F_c/J``, viscous
    ``a_v = sigma2/J``, gravity ``a_g = tau_g/J``, deadzone breakpoints
    ``d_r``, ``d_l`` in V), as ``bsmc identify`` does.

    Runs are stacked with shared parameters: one at the vertical operating
    point (``bsmc excite --q0 1.5708``) determines the gain, friction and
    deadzone, one near the horizontal the gravity term. The method (no
    differentiation of the angle, robust to encoder quantization) and its
    assumptions are in docs/IDENTIFY.md.

    Args:
        runs: one run or a list of them; each a path (CSV with a header
            row, or a bsmc MCAP log ending in ``.mcap``), a ``(t, volts, y)``
            tuple of 1-D arrays (s, V applied over ``[t_i, t_i+1)``, rad) or
            a :class:`bsmc.Run` recorded by :func:`bsmc.simulate`.
        scenario: a base scenario (name or TOML path): its inertia is the
            default ``inertia`` and :meth:`Identification.to_toml` keeps its
            ``[plant]`` and writes the identified values into ``[nominal]``.
        overrides: dotted keys applied to ``scenario`` (as ``--set``).
        inertia: the link's inertia J (kg m^2), taken as known: the physical
            values and the TOML's constants. Default: the base scenario's
            ``J`` (``plant.J``, or ``m L^2 / 3``; the paper's link without one).
        time_column, voltage_column, angle_column: the CSV columns (the
            defaults are ``bsmc run --csv``'s).
        half_width: half-width of the modulating windows (s).
        gravity: ``False`` fixes ``a_g = 0`` (a joint whose axis is vertical).
        min_speed: the speed ``|q'|`` (rad/s) below which a sample counts as
            sticking; a window with more than 5 % of such samples is left
            out (default 0.01, as ``--min-speed``). Raise it to fit only the
            sliding regime when the joint's friction at low speed is not
            the model's (docs/IDENTIFY.md section 8).

    Returns:
        An :class:`Identification`: ``estimates``, ``std_errors`` (dicts by
        name), ``covariance`` (7x7 numpy array over ``parameters``),
        ``physical`` (with J), ``report()``, ``to_toml(path)``.

    Raises:
        ConfigError: a missing file or column, too short a run, a run
            without motion, a parameter the runs do not determine, a bad
            option; names what is wrong.
        TypeError: a run that is not a path, a tuple of three arrays or a Run.
        KeyboardInterrupt: Ctrl-C, which stops the fit at its next step
            (a linear solve or a Gauss-Newton iteration: milliseconds).
    """
    if isinstance(runs, (str, os.PathLike)) or _is_run(runs) or _is_triple(runs):
        items: Sequence[Any] = [runs]
    else:
        items = list(runs)
    converted = []
    for r in items:
        if _is_run(r):
            converted.append((r.t, r.voltage, r.y))
        else:
            converted.append(r)
    return _bsmc._identify(
        converted,
        (time_column, voltage_column, angle_column),
        float(half_width),
        bool(gravity),
        scenario,
        overrides,
        inertia,
        None if min_speed is None else float(min_speed),
    )


def _is_run(x: Any) -> bool:
    return all(hasattr(x, a) for a in ("t", "voltage", "y", "metrics"))


def _is_triple(x: Any) -> bool:
    """A ``(t, volts, y)`` tuple of arrays (not a list of three runs)."""
    if not isinstance(x, tuple) or len(x) != 3:
        return False
    return not any(isinstance(e, (str, os.PathLike, tuple)) or _is_run(e) for e in x)
