"""``--json`` everywhere: every command prints one strict JSON object on stdout (its summary record), and only that.

The jobs run with tiny settings (the sweeps, loads) or as stand-ins that return a summary of the real type
holding a NaN and an infinity (model-error, reproduce: their quick runs take a minute), so that the test runs
in well under a minute; the records' strict form is tested on its own.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rss6_pin.analysis.executor import SERIAL
from rss6_pin.cli.app import COMMANDS, main
from rss6_pin.records import NOT_IN_JSON, as_dict, to_json


def strict(text: str) -> object:
    """Parse ``text`` as strict JSON: NaN and ±Infinity are refused, as strict parsers do."""
    def refuse(name: str):
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


# ----------------------------------------------------------------------------- the records
def test_records_are_strict_json_with_the_reason_of_each_null(tmp_path):
    from dataclasses import dataclass, field

    @dataclass(frozen=True)
    class Summary:
        folder: Path
        peak_nm: float
        gci: float
        per_joint_nm: tuple[float, ...]
        table: dict = field(metadata=NOT_IN_JSON)

    record = Summary(tmp_path, np.float64(1.5), math.nan, (1.0, math.inf, -math.inf), {"huge": np.zeros(3)})
    data = strict(to_json(record))
    assert data == {"folder": str(tmp_path), "peak_nm": 1.5, "gci": None, "gci_null_reason": "NaN",
                    "per_joint_nm": [1.0, None, None],
                    "per_joint_nm_null_reason": "entries that are not finite (+inf, -inf) are null"}
    assert as_dict({"a": np.arange(2), "b": {"c": np.int64(3)}}) == {"a": [0, 1], "b": {"c": 3}}


def test_finite_json_is_written_as_before():
    value = {"x": [0.1, 2.5e-16, -0.0], "y": "Γ", "z": (1, 2)}
    assert to_json(value) == json.dumps(value, indent=2)


# ----------------------------------------------------------------------------- every command
def _stand_in(summary_type, **values):
    """A job that writes nothing and returns a ``summary_type`` of ``values`` (its other fields empty)."""
    def run(out, design=None, settings=None, executor=None):
        Path(out).mkdir(parents=True, exist_ok=True)
        fields = {name: values.get(name) for name in summary_type.__dataclass_fields__}
        return summary_type(**{**fields, "folder": Path(out)})
    return run


@pytest.fixture
def tiny_jobs(monkeypatch):
    from rss6_pin.analysis.model_error import job as model_error
    from rss6_pin.analysis.reproduction import job as reproduction
    from rss6_pin.analysis.sweeps import singularity as ss
    from rss6_pin.analysis.sweeps import workspace as ws

    tiny_ws = ws.WorkspaceSettings(resolution_m=0.01, search_resolution_m=0.02, orientation_step_rad=math.radians(4.0),
                                   orientation_search_step_rad=math.radians(8.0), dexterous_resolution_m=0.02,
                                   cone_rings=1, cone_azimuths=4, torque_resolution_m=0.06,
                                   torque_step_rad=math.radians(16.0), inscribed_anywhere=False)
    tiny_ss = ss.SingularitySettings(map_resolution_m=0.02, map_step_rad=math.radians(8.0), starts=2, seed=0)
    real_ws, real_ss = ws.run_workspace, ss.run_singularity
    monkeypatch.setattr(ws, "run_workspace", lambda out, design, settings, executor: real_ws(out, design, tiny_ws,
                                                                                            SERIAL))
    monkeypatch.setattr(ss, "run_singularity", lambda out, design, settings, executor: real_ss(out, design, tiny_ss,
                                                                                              SERIAL))
    monkeypatch.setattr(model_error, "run_model_error", _stand_in(
        model_error.ModelErrorSummary, files=("bounds.json",), variants=("paper",), F_max_nm=(math.nan,),
        F_per_joint_nm=((0.1,) * 6,), bounds=()))
    monkeypatch.setattr(reproduction, "run_reproduce", _stand_in(
        reproduction.ReproduceSummary, files=("tables.json",), fitted_latency_s=math.inf, fit_target_reached=False,
        ranking=({"case": "I", "smc_peak": math.nan},), tables={}))
    from rss6_pin.analysis.reproduction import retune

    monkeypatch.setattr(retune, "load_declared_bounds", lambda path, design: {})
    retune_stand_in = _stand_in(reproduction.RetuneSummary, files=("tables.json",),
                                rows=({"certificate_ratio_max": math.inf},), tables={})
    monkeypatch.setattr(reproduction, "run_retune", lambda out, bounds, *rest: retune_stand_in(out, *rest))


def _argv(name: str, tmp_path: Path) -> list[str]:
    config = tmp_path / "sweep.toml"
    config.write_text('method = "lhs"\nsamples = 1\n[fields.r_p]\nrange = [0.14, 0.15]\n')
    out = str(tmp_path / name)
    return {
        "ik": ["ik", "--offset", "1", "0", "0"],
        "fk": ["fk", "--theta", "1", "2", "3", "4", "5", "6"],
        "jacobian": ["jacobian", "--rpy", "1", "0", "0"],
        "urdf": ["urdf", "--out", str(tmp_path / "rss6.urdf")],
        "view": ["view", "--html", str(tmp_path / "view.html")],
        "model-error": ["model-error", "--quick", "--out", out],
        "reproduce": ["reproduce", "--quick", "--out", out],
        "retune": ["retune", "--quick", "--bounds", str(tmp_path / "bounds.json"), "--out", out],
        "loads": ["loads", "--quick", "--out", out],
        "export-mjcf": ["export-mjcf", "--out", str(tmp_path / "rss6.xml")],
        "workspace": ["workspace", "--out", out],
        "singularity": ["singularity", "--out", out],
        "design-sweep": ["design-sweep", "--quick", "--workers", "1", "--config", str(config), "--out", out],
    }[name]


NAMES = ["ik", "fk", "jacobian", "urdf", "view", "model-error", "reproduce", "retune", "loads", "export-mjcf",
         "workspace", "singularity", "design-sweep"]


def test_the_list_covers_every_command():
    assert len(NAMES) == len(COMMANDS)


@pytest.mark.parametrize("name", NAMES)
def test_every_command_prints_one_strict_json_object(tmp_path, capsys, tiny_jobs, name):
    code = main([*_argv(name, tmp_path), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    data = strict(out)  # the whole of stdout is one object
    assert isinstance(data, dict) and data["command"] == name
    if name not in ("ik", "fk", "jacobian"):
        assert data["files"], data
    if name in ("model-error", "reproduce", "retune", "loads", "workspace", "singularity", "design-sweep"):
        assert data["folder"] == str(tmp_path / name)
        assert all((tmp_path / name / f).exists() for f in data["files"]) or name in ("model-error", "reproduce",
                                                                                     "retune")


def test_a_stand_in_null_carries_its_reason(tmp_path, capsys, tiny_jobs):
    assert main([*_argv("reproduce", tmp_path), "--json"]) == 0
    data = strict(capsys.readouterr().out)
    assert data["fitted_latency_s"] is None and data["fitted_latency_s_null_reason"] == "+inf"
    assert "tables" not in data  # the content of tables.json stays in its file


def test_errors_stay_json_on_stderr_with_nothing_on_stdout(capsys):
    assert main(["singularity", "--seed", "-1", "--out", "x", "--json"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and strict(err)["rule"].startswith("argument --seed")


def test_a_first_run_says_once_that_the_kernels_compile(tmp_path, capsys, tiny_jobs, monkeypatch):
    from rss6_pin.cli import compilation

    monkeypatch.setattr(compilation, "uncached_kernels", lambda modules=None: ["kernels.ik_kernel"] * 40)
    assert main([*_argv("reproduce", tmp_path), "--json"]) == 0
    out, err = capsys.readouterr()
    assert strict(out)["command"] == "reproduce"
    assert err.count("rss6: compiling the kernels (first run, about 30 s") == 1
