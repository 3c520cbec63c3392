"""``bsmc.identify`` (issue #16): the simulator's own plant identified from
``bsmc excite`` runs given as files, as arrays and as ``bsmc.Run`` objects;
the TOML it writes configures ``simulate`` and ``Controller``; bad input
raises ``ConfigError``/``TypeError`` naming what is wrong."""

from __future__ import annotations

import json
import math
import os
import subprocess
from pathlib import Path
from typing import Dict, Tuple

import numpy as np
import pytest

import bsmc

# the paper's link (docs/MODEL.md section 1) in acceleration units
J = 3.59 * 0.41**2 / 3
TRUTH = {
    "b_u": 65.5 * 1.82e-2 / 0.8294 / J,
    "a_c": 0.054 / J,
    "a_g": 3 * 9.806 / 0.41,
    "d_r": 0.3,
    "d_l": -0.32,
}


@pytest.fixture(scope="module")
def excited(tmp_path_factory: pytest.TempPathFactory) -> Dict[str, Tuple[Path, Path]]:
    """`bsmc excite` at the vertical and the horizontal point: (reference, run CSV)."""
    exe = os.environ.get("BSMC_BIN")
    if not exe:
        pytest.skip("BSMC_BIN is not set (scripts/test-python.sh sets it)")
    d = tmp_path_factory.mktemp("excite")
    out = {}
    for name, q0 in [("vertical", "1.5707963267948966"), ("horizontal", "0")]:
        ref, run = d / f"{name}.csv", d / f"{name}-run.csv"
        subprocess.run(
            [exe, "excite", "--q0", q0, "--v-limit", "12", "--out", str(ref),
             "--run-csv", str(run)],
            check=True, capture_output=True, text=True,
        )
        out[name] = (ref, run)
    return out


def check(fit: bsmc.Identification, factor: float = 1.0) -> None:
    e = fit.estimates
    assert abs(e["b_u"] / TRUTH["b_u"] - 1) < 0.05 * factor, e
    assert abs(e["a_c"] / TRUTH["a_c"] - 1) < 0.15 * factor, e
    assert abs(e["a_g"] / TRUTH["a_g"] - 1) < 0.05 * factor, e
    assert abs(e["d_r"] - TRUTH["d_r"]) < 0.1 * factor, e
    assert abs(e["d_l"] - TRUTH["d_l"]) < 0.1 * factor, e


def test_identifies_the_plant_from_excite_runs(excited: Dict[str, Tuple[Path, Path]],
                                              tmp_path: Path) -> None:
    runs = [excited["vertical"][1], str(excited["horizontal"][1])]
    fit = bsmc.identify(runs, scenario="paper-sim-vertical")
    check(fit)
    assert fit.parameters == ("b_r", "b_l", "a_g", "a_c", "a_v", "d_r", "d_l")
    cov = fit.covariance
    assert cov.shape == (7, 7) and cov.dtype == np.float64
    assert np.allclose(cov, cov.T)
    for i, name in enumerate(fit.parameters):
        assert fit.std_errors[name] == pytest.approx(math.sqrt(cov[i, i]))
        assert fit.std_errors[name] > 0
    assert fit.inertia == pytest.approx(J)
    assert fit.physical["F_c"] == pytest.approx(0.054, rel=0.15)
    assert fit.physical["K_u"] == pytest.approx(1.4373, rel=0.05)
    assert "std err" in fit.report()
    assert json.loads(fit.to_json())["windows_used"] == fit.windows_used
    w = fit.windows()
    assert len(w["t"]) == fit.windows_used
    assert np.sqrt(np.mean((w["measured"] - w["fitted"]) ** 2)) == pytest.approx(fit.residual_rms)
    assert [r["used"] > 100 for r in fit.runs] == [True, True]
    assert "b_u=" in repr(fit)
    # the standard errors' noise model: about the 1e-4 rad... here an ideal
    # encoder, so the residuals are the simulator's model error
    assert 0 < fit.angle_noise_rad < 1e-4

    # the TOML: [nominal] over paper-sim-vertical's [plant]
    toml = tmp_path / "identified.toml"
    text = fit.to_toml(toml)
    assert toml.read_text() == text and "[nominal]" in text
    ident = bsmc.simulate(toml, "bsdfc").metrics["rms_error_rad"]
    true = bsmc.simulate("paper-sim-vertical", "bsdfc").metrics["rms_error_rad"]
    assert ident < 1.5 * true, (ident, true)
    ctl = bsmc.Controller("bsdfc", toml)
    assert ctl.q0_rad == pytest.approx(math.pi / 2)
    # without a base: the identified values are the [plant]
    plain = bsmc.identify(runs).to_toml()
    assert "[nominal]" not in plain or "k_t" not in plain.split("[nominal]")[1]
    # the inertia and gravity torque as they are, not a stand-in mass and length
    assert "\nJ = 0.2011" in plain and "\ntau_g = " in plain
    # a minimum speed leaves the slow windows out (--min-speed)
    fast = bsmc.identify(runs, min_speed=0.1)
    assert fast.windows_used < fit.windows_used / 2
    assert fast.estimates["b_u"] == pytest.approx(fit.estimates["b_u"], rel=0.05)


def test_arrays_and_runs_give_the_file_result(excited: Dict[str, Tuple[Path, Path]]) -> None:
    from_files = bsmc.identify([p[1] for p in excited.values()])
    runs = []
    for name, (ref, _) in excited.items():
        lines = [ln for ln in ref.read_text().splitlines() if ln and not ln.startswith("#")]
        duration = float(lines[-1].split(",")[0])
        runs.append(bsmc.simulate("paper-sim", "bc", overrides={
            "reference.kind": "csv", "reference.file": str(ref),
            "q0_rad": math.pi / 2 if name == "vertical" else 0.0,
            "controller.v_max_volts": 12.0, "duration_secs": duration,
        }))
    from_runs = bsmc.identify(runs)
    from_arrays = bsmc.identify([(r.t, r.voltage, r.y) for r in runs])
    for k, v in from_files.estimates.items():
        assert from_runs.estimates[k] == pytest.approx(v, rel=1e-9), k
        assert from_arrays.estimates[k] == from_runs.estimates[k], k
    # one run alone (a Run, not a list): the horizontal run never reverses
    # the drive, so the left breakpoint is not identifiable
    with pytest.raises(bsmc.ConfigError, match="d_l"):
        bsmc.identify(runs[1])


def test_bad_input_raises_naming_what_is_wrong(tmp_path: Path) -> None:
    bad = tmp_path / "cols.csv"
    bad.write_text("time,u,angle\n0,1,0\n0.002,1,0\n")
    with pytest.raises(bsmc.ConfigError, match="no column `t`"):
        bsmc.identify(bad)
    with pytest.raises(bsmc.ConfigError, match="too short"):
        bsmc.identify(bad, time_column="time", voltage_column="u", angle_column="angle")
    t = np.arange(5000) * 0.002
    with pytest.raises(bsmc.ConfigError, match="no motion"):
        bsmc.identify((t, np.full_like(t, 0.1), np.full_like(t, 0.5)))
    with pytest.raises(bsmc.ConfigError, match="does-not-exist"):
        bsmc.identify(tmp_path / "does-not-exist.csv")
    with pytest.raises(bsmc.ConfigError, match="inertia"):
        bsmc.identify((t, t, t), inertia=-1.0)
    with pytest.raises(bsmc.ConfigError, match="min_speed"):
        bsmc.identify((t, t, t), min_speed=-1.0)
    with pytest.raises(bsmc.ConfigError, match="minimum speed"):
        bsmc.identify((t, np.full_like(t, 0.1), np.full_like(t, 0.5)), min_speed=100.0)
    with pytest.raises(bsmc.ConfigError, match="not finite"):
        bsmc.identify((t, np.full_like(t, np.nan), t))
    with pytest.raises(TypeError, match=r"runs\[0\]"):
        bsmc.identify([42])
    with pytest.raises(ValueError, match="1-D"):
        bsmc.identify((np.zeros((2, 2)), t, t))
