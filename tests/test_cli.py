"""Tests of the ``rss6`` command line (rss6_pin.cli).

References: the library functions the CLI wraps (one algorithm against another, same
inputs, so the tolerances are a few ulps), closed forms at home (θ = 0), and the
ik → fk round trip, whose tolerance is set by the Newton solver's 1e-12 m closure.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from rss6_pin import Design, home_pose, singularity_measures
from rss6_pin.cli.app import get_argument_parser, main
from rss6_pin.kinematics.jacobian import jacobian


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def run_json(capsys, *argv: str) -> dict:
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    return json.loads(out)


def subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = get_argument_parser()
    (action,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


# ----------------------------------------------------------------------------- parser
def test_every_subcommand_is_registered_with_func_and_design_options():
    commands = subcommands()
    assert {"ik", "fk", "jacobian", "urdf"} <= set(commands)
    for name, sub in commands.items():
        assert callable(sub.get_default("func")), name
        options = {s for a in sub._actions for s in a.option_strings}
        assert {"--design", "--payload", "--help"} <= options, name


def test_top_level_help_lists_subcommands(capsys):
    code, out, _ = run(capsys, "--help")
    assert code == 0
    for name in subcommands():
        assert name in out


@pytest.mark.parametrize("name", sorted(subcommands()))
def test_subcommand_help(capsys, name):
    code, out, _ = run(capsys, name, "--help")
    assert code == 0
    assert out.startswith(f"usage: rss6 {name}")
    assert "--design" in out and "--payload" in out


def test_no_subcommand_is_a_usage_error(capsys):
    code, _, err = run(capsys)
    assert code == 2
    assert "required" in err


# ----------------------------------------------------------------------------- ik
def test_ik_table_at_home(capsys):
    code, out, err = run(capsys, "ik")
    assert code == 0, err
    z_home_mm = Design.paper().z_home * 1e3
    assert f"{z_home_mm:.3f}" in out
    assert "Γ_i [mm²]" in out and "θ_i [deg]" in out
    legs = [line.split() for line in out.splitlines() if line.split()[:1] in (["1"], ["2"], ["3"],
                                                                          ["4"], ["5"], ["6"])]
    assert [row[0] for row in legs] == ["1", "2", "3", "4", "5", "6"]
    for row in legs:
        assert row[1] == "0.000000"  # θ_i = 0 at home, no "-0.000000"
        assert float(row[2]) > 0  # Γ_i > 0: reachable


def test_ik_json_at_home(capsys):
    data = run_json(capsys, "ik")
    design = Design.paper()
    p_home, _ = home_pose(design)
    # θ = 0 at home: the closed form gives |θ| ~ 1e-15 rad (one atan2 of rounded terms).
    np.testing.assert_allclose(data["theta_rad"], np.zeros(6), rtol=0, atol=1e-12)
    np.testing.assert_allclose(data["theta_deg"], np.zeros(6), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(data["position_m"], p_home)
    np.testing.assert_array_equal(data["offset_from_home_m"], np.zeros(3))
    np.testing.assert_array_equal(data["rotation"], np.eye(3))
    assert len(data["gamma_m2"]) == 6 and min(data["gamma_m2"]) > 0
    assert data["design"] == {"file": None, "payload_mass_kg": 0.0, "z_home_m": design.z_home}


@pytest.mark.parametrize(("offset", "rpy", "violated"), [
    (("10", "0", "20"), ("5", "0", "0"), ()),
    (("0", "0", "150"), ("0", "0", "0"), ("cone of the joints at A_i", "travel of the input links")),
])
def test_ik_shows_each_limit_margin_as_the_workspace_sweep_computes_it(capsys, tmp_path, offset, rpy, violated):
    """The margins of rss6 ik (NumPy reference, one pose) equal the compiled kernel's that the workspace sweep runs;
    the cone margins are the cone less the largest tilt shown; the violated limits say NO; a batch gives the same."""
    from rss6_pin.kinematics.limits import JointLimits, limit_margins

    data = run_json(capsys, "ik", "--offset", *offset, "--rpy", *rpy)
    design, limits = Design.paper(), JointLimits()
    compiled = limit_margins(design, limits, np.array([data["position_m"]]), np.array([data["rotation"]]),
                             np.array([data["theta_rad"]]))
    for name, value in data["limit_margins"].items():
        np.testing.assert_allclose(value, getattr(compiled, name)[0], rtol=1e-12, atol=1e-13)
    assert data["limit_margins"]["cone_a_rad"] == pytest.approx(limits.cone_a_rad - max(data["joint_tilt_a_rad"]))
    assert data["limit_margins"]["cone_b_rad"] == pytest.approx(limits.cone_b_rad - max(data["joint_tilt_b_rad"]))
    assert data["admissible"] is (not violated)
    code, out, _ = run(capsys, "ik", "--offset", *offset, "--rpy", *rpy)
    shown_no = {line.split("  ")[1].strip() for line in out.splitlines() if line.rstrip().endswith(" NO")}
    assert code == 0 and shown_no == set(violated)
    home = home_pose(design)[0] / 1e-3
    row = dict(zip(("x_mm", "y_mm", "z_mm"), home + np.array(offset, dtype=float), strict=True))
    row |= dict(zip(("roll_deg", "pitch_deg", "yaw_deg"), np.array(rpy, dtype=float), strict=True))
    (tmp_path / "pose.csv").write_text(",".join(row) + "\n" + ",".join(map(str, row.values())) + "\n")
    run_json(capsys, "ik", "--input", str(tmp_path / "pose.csv"), "--output", str(tmp_path / "out.csv"))
    import pandas as pd

    batch = pd.read_csv(tmp_path / "out.csv").iloc[0]
    assert batch["margin_travel_deg"] == pytest.approx(np.degrees(data["limit_margins"]["travel_rad"]), rel=1e-9)
    assert batch["margin_link_clearance_mm"] == pytest.approx(data["limit_margins"]["link_clearance_m"] * 1e3,
                                                              rel=1e-9)
    assert bool(batch["admissible"]) is data["admissible"]


def test_ik_position_offset_and_orientation_options_agree(capsys):
    z_home_mm = Design.paper().z_home * 1e3
    by_offset = run_json(capsys, "ik", "--offset", "10", "-5", "3", "--rpy", "2", "-3", "1")
    by_position = run_json(capsys, "ik", "--position", "10", "-5", str(z_home_mm + 3),
                           "--rpy", "2", "-3", "1")
    # Offset and absolute position differ by the rounding of z_home_mm + 3 through text: ~1e-13 mm.
    np.testing.assert_allclose(by_offset["theta_rad"], by_position["theta_rad"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(by_offset["position_m"], by_position["position_m"], rtol=0, atol=1e-15)
    # A pure yaw written as Z-Y-Z (φ, 0, 0) is the same rotation as rpy (0, 0, φ).
    yaw = run_json(capsys, "ik", "--rpy", "0", "0", "7")
    zyz = run_json(capsys, "ik", "--zyz", "7", "0", "0")
    np.testing.assert_allclose(yaw["theta_rad"], zyz["theta_rad"], rtol=0, atol=1e-14)


def test_ik_echoes_the_rpy_angles_given(capsys):
    # --rpy in, rpy_deg out: rpy_from_matrix(rpy(r, p, y)) = (r, p, y) away from |pitch| = 90°,
    # to a few ulps of the degree values.
    data = run_json(capsys, "ik", "--rpy", "2", "-3", "1")
    np.testing.assert_allclose(data["rpy_deg"], [2, -3, 1], rtol=0, atol=1e-12)
    # Right-hand rule: R e_x has z component -sin(pitch), so pitch -3° lifts the platform x axis.
    assert np.array(data["rotation"])[2, 0] == pytest.approx(np.sin(np.radians(3)), rel=1e-12)


def test_ik_fk_round_trip_through_json(capsys):
    pose = ("--offset", "5", "-4", "-10", "--rpy", "3", "-2", "1")
    ik = run_json(capsys, "ik", *pose)
    fk = run_json(capsys, "fk", "--theta", *map(repr, ik["theta_deg"]))
    # Newton stops at a 1e-12 m closure residual; J is well conditioned here (cond ~ 2),
    # so the pose agrees to ~1e-11 m and rad; degrees through text add ~1e-16 relative.
    np.testing.assert_allclose(fk["position_m"], ik["position_m"], rtol=0, atol=1e-10)
    np.testing.assert_allclose(fk["rotation"], ik["rotation"], rtol=0, atol=1e-10)
    np.testing.assert_allclose(fk["rpy_deg"], ik["rpy_deg"], rtol=0, atol=1e-8)
    assert fk["max_closure_residual_m"] <= 1e-12
    assert len(fk["closure_residual_m"]) == 6


def test_fk_table(capsys):
    code, out, err = run(capsys, "fk", "--theta", "5", "5", "5", "5", "5", "5",
                         "--guess-offset", "0", "0", "5")
    assert code == 0, err
    assert "max closure residual" in out and "offset from home [mm]" in out


# ----------------------------------------------------------------------------- jacobian
def test_jacobian_json_equals_library(capsys):
    data = run_json(capsys, "jacobian", "--offset", "5", "10", "-15", "--rpy", "3", "1", "-2")
    design = Design.paper()
    position, rotation = np.array(data["position_m"]), np.array(data["rotation"])
    # Same function on the same floats (JSON round-trips doubles exactly): equal to the ulp.
    np.testing.assert_allclose(data["jacobian"], jacobian(design, position, rotation), rtol=1e-15, atol=0)
    measures = singularity_measures(design, position, rotation)
    assert data["det_jq_m12"] == pytest.approx(measures.det_jq, rel=1e-15)
    assert data["det_jx_m9"] == pytest.approx(measures.det_jx, rel=1e-15)
    assert data["condition_number"] == pytest.approx(measures.condition, rel=1e-12)
    assert data["characteristic_length_m"] == design.r_p
    assert data["jacobian_frame"] == "world"
    assert data["jacobian_columns"][0] == "v_x [m/s]" and data["jacobian_columns"][5] == "omega_z [rad/s]"


def test_jacobian_length_option_and_table(capsys):
    data = run_json(capsys, "jacobian", "--length", "100")
    assert data["characteristic_length_m"] == pytest.approx(0.1, rel=1e-15)
    p, r = home_pose(Design.paper())
    assert data["condition_number"] == pytest.approx(
        singularity_measures(Design.paper(), p, r, length_m=0.1).condition, rel=1e-12)
    code, out, _ = run(capsys, "jacobian")
    assert code == 0
    assert "det J_q" in out and "det J_x" in out and "L = 145 mm" in out
    assert "ω_z [rad/s]" in out and "world frame" in out


# ----------------------------------------------------------------------------- errors
def test_unreachable_pose_is_one_line_exit_2(capsys):
    code, out, err = run(capsys, "ik", "--offset", "200", "0", "0")
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("rss6: error: leg ")
    assert "Γ = -" in lines[0] and "out of reach" in lines[0]
    assert "Traceback" not in err


def test_unreachable_jacobian_exit_2(capsys):
    code, _, err = run(capsys, "jacobian", "--offset", "0", "0", "300")
    assert code == 2
    assert err.startswith("rss6: error: ") and "leg 1: Γ = -" in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["ik", "--position", "nan", "0", "170"], "not a finite number"),
        (["ik", "--rpy", "0", "inf", "0"], "not a finite number"),
        (["ik", "--offset", "1", "2"], "expected 3 arguments"),
        (["ik", "--offset", "1", "2", "x"], "'x' is not a number"),
        (["ik", "--offset", "0", "0", "0", "--position", "0", "0", "170"], "not allowed with"),
        (["ik", "--rpy", "0", "0", "0", "--zyz", "0", "0", "0"], "not allowed with"),
        (["fk", "--theta", "0", "0", "0", "0", "0"], "expected 6 arguments"),
        (["fk"], "one of the arguments --theta --input is required"),
        (["ik", "--payload", "-1"], "must be >= 0"),
        (["ik", "--design", "/nonexistent/design.toml"], "not an existing file"),
        (["jacobian", "--length", "0"], "must be > 0"),
        (["urdf", "--out", "/nonexistent/dir/robot.urdf"], "does not exist"),
        # a name that is not UTF-8 (a surrogate-escaped byte, as Python decodes it from argv): refused up front
        (["urdf", "--out", "robot\udcff.urdf"], "is not valid UTF-8"),
        (["workspace", "--quick", "--out", "sweep\udcff"], "is not valid UTF-8"),
        (["loads", "--quick", "--out", "loads\udcfe"], "is not valid UTF-8"),
        (["reproduce", "--quick", "--out", "run\udcfe"], "is not valid UTF-8"),
    ],
)
def test_bad_arguments_are_refused_by_argparse(capsys, argv, message):
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert message in err
    assert err.startswith("usage: rss6 ")
    assert "Traceback" not in err


def test_invalid_design_file_is_an_rss6_error(capsys, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("l1 = -0.08\n")
    code, _, err = run(capsys, "ik", "--design", str(path))
    assert code == 2
    assert err == "rss6: error: design field 'l1' = -0.08: must be > 0\n"


# ----------------------------------------------------------------------------- design options
def test_design_file_and_payload(capsys, tmp_path):
    design = dataclasses.replace(Design.paper(), r_b=0.26, l2=0.3)
    path = tmp_path / "design.toml"
    design.to_toml(path)
    data = run_json(capsys, "ik", "--design", str(path))
    assert data["design"] == {"file": str(path), "payload_mass_kg": design.payload_mass, "z_home_m": design.z_home}
    assert data["design"]["z_home_m"] != pytest.approx(Design.paper().z_home)
    np.testing.assert_array_equal(data["position_m"], home_pose(design)[0])
    np.testing.assert_allclose(data["theta_rad"], np.zeros(6), rtol=0, atol=1e-12)
    jac = run_json(capsys, "jacobian", "--design", str(path))
    p, r = home_pose(design)
    np.testing.assert_allclose(jac["jacobian"], jacobian(design, p, r), rtol=1e-15, atol=0)


# ----------------------------------------------------------------------------- urdf
def test_urdf_stdout_and_out(capsys, tmp_path):
    from rss6_pin.dynamics.urdf import urdf_string  # the contract: urdf_string(design) -> str

    design = dataclasses.replace(Design.paper(), payload_mass=0.2)
    code, out, err = run(capsys, "urdf", "--payload", "0.2")
    assert code == 0, err
    assert out.rstrip("\n") == urdf_string(design).rstrip("\n")
    assert ET.fromstring(out).tag == "robot"
    target = tmp_path / "rss6.urdf"
    code, out, err = run(capsys, "urdf", "--payload", "0.2", "--out", str(target))
    assert code == 0, err
    assert str(target) in out
    assert target.read_text() == urdf_string(design)


# ----------------------------------------------------------------------------- console script
def test_console_script_help_and_error_exit():
    """The installed ``rss6`` script: found beside this Python (its environment's scripts folder, so the test holds
    in a virtualenv that is not activated) or else on PATH."""
    beside = Path(sys.executable).parent / "rss6"
    exe = str(beside) if beside.is_file() else shutil.which("rss6")
    assert exe is not None, "console script rss6 not installed: run pip install -e '.[test]'"
    done = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    for name in ("ik", "fk", "jacobian", "urdf"):
        assert name in done.stdout
    done = subprocess.run([exe, "ik", "--offset", "200", "0", "0"], capture_output=True, text=True,
                          timeout=120, check=False)
    assert done.returncode == 2
    assert done.stderr.startswith("rss6: error: leg ") and "Traceback" not in done.stderr


# ------------------------------------------------------------------------- issue 7: an honest CLI
def test_negative_numbers_in_scientific_form_are_numbers(capsys):
    data = run_json(capsys, "ik", "--offset", "-1e-3", "-2.5E+0", "-.5", "--rpy", "-1e-2", "0", "0")
    assert np.allclose(data["offset_from_home_m"], [-1e-6, -2.5e-3, -0.5e-3], rtol=1e-12, atol=0)
    assert data["rpy_deg"][0] == pytest.approx(-1e-2, rel=1e-9)


def test_an_unwritable_output_folder_is_a_file_error_exit_1(capsys):
    code, _, err = run(capsys, "model-error", "--quick", "--out", "/proc/rss6-cannot-write-here/out")
    assert code == 1
    assert err.startswith("rss6: error: out = ") and "cannot be written" in err


def test_model_error_refuses_a_known_payload_and_takes_a_range(capsys, tmp_path):
    code, _, err = run(capsys, "model-error", "--quick", "--payload", "0.2", "--out", str(tmp_path / "m"))
    assert code == 2 and "--payload-range" in err
    code, _, err = run(capsys, "model-error", "--quick", "--payload-range", "0.3", "0.1", "--out", str(tmp_path / "m"))
    assert code == 2 and "reversed" in err
    assert not (tmp_path / "m").exists()


# ------------------------------------------------------------------------- issue 22: promises the CLI keeps
@pytest.mark.parametrize("argv, field", [
    (("ik", "--payload", "0.1"), "the kinematics do not depend on the payload"),
    (("jacobian", "--payload", "0.1"), "the kinematics do not depend on the payload"),
    (("loads", "--payload", "0.1", "--out", "never"), "each case sets its own payload"),
    (("singularity", "--payload", "0.1", "--out", "never"), "do not depend on the payload"),
])
def test_a_payload_a_command_cannot_use_is_refused_with_the_reason(capsys, argv, field):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.startswith("rss6: error: --payload = 0.1: ") and field in err
    assert not Path("never").exists()


@pytest.mark.parametrize("argv", [
    ("loads", "--seed", "-1", "--out", "never"),
    ("singularity", "--seed", "-1", "--out", "never"),
    ("model-error", "--seed", "-1", "--out", "never"),
    ("singularity", "--starts", "0", "--out", "never"),
    ("workspace", "--workers", "0", "--out", "never"),
])
def test_seeds_and_counts_are_refused_at_once_in_one_line(capsys, argv):
    code, _, err = run(capsys, *argv)
    assert code == 2 and "Traceback" not in err
    assert err.splitlines()[-1].startswith("rss6: error: argument --")
    assert not Path("never").exists()


def test_an_unwritable_model_file_names_the_file_not_a_temporary(capsys, tmp_path, monkeypatch):
    import os

    monkeypatch.setattr(os, "access", lambda *args, **kwargs: True)  # as for root, who passes the access test
    code, _, err = run(capsys, "export-mjcf", "--out", "/proc/rss6-nope.xml")
    assert code == 1
    assert "/proc/rss6-nope.xml" in err and ".tmp" not in err


def test_a_reader_gone_away_ends_quietly():
    code = "; ".join([
        "import subprocess, sys",
        "p = subprocess.Popen([sys.executable, '-c', 'from rss6_pin.cli import main; raise SystemExit(main())', "
        "'urdf'], stdout=subprocess.PIPE, stderr=subprocess.PIPE)",
        "p.stdout.close()",
        "err = p.stderr.read().decode()",
        "print(p.wait()); print(repr(err))",
    ])
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    status, err = done.stdout.splitlines()
    assert status == "0" and err == "''"


def test_batch_ik_then_fk_round_trip_marks_the_unreachable_row(capsys, tmp_path):
    import pandas as pd

    home = home_pose(Design.paper())[0] / 1e-3
    poses = pd.DataFrame({"x_mm": [home[0], 10.0, 0.0, 3.0], "y_mm": [home[1], -5.0, 0.0, 2.0],
                          "z_mm": [home[2], home[2] + 4.0, home[2] + 900.0, home[2] - 6.0],
                          "roll_deg": [0.0, 3.0, 0.0, -2.0], "pitch_deg": [0.0, 0.0, 0.0, 4.0],
                          "yaw_deg": [0.0, 0.0, 0.0, 1.0]})
    poses.to_csv(tmp_path / "poses.csv", index=False)
    angles = tmp_path / "angles.parquet"
    data = run_json(capsys, "ik", "--input", str(tmp_path / "poses.csv"), "--output", str(angles))
    assert (data["rows"], data["ok"], data["unreachable"], data["failed"]) == (4, 3, 1, 0)
    table = pd.read_parquet(angles)
    assert list(table["status"]) == ["ok", "ok", "unreachable", "ok"]
    assert "leg" in table["reason"][2] and table["reason"][0] == ""
    assert np.all(np.isnan(table.loc[2, [f"theta{i}_deg" for i in range(1, 7)]].to_numpy(dtype=float)))
    np.testing.assert_allclose(table.loc[0, [f"theta{i}_deg" for i in range(1, 7)]].to_numpy(dtype=float), 0.0,
                               atol=1e-9)
    back = tmp_path / "poses_back.csv"
    code, out, err = run(capsys, "fk", "--input", str(angles), "--output", str(back))
    assert code == 0 and "3 ok" in out and "1 failed" in out, err
    again = pd.read_csv(back, keep_default_na=False, na_values=[""])
    assert list(again["status"]) == ["ok", "ok", "failed", "ok"]
    ok = again["status"] == "ok"
    for column in ("x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg"):
        np.testing.assert_allclose(again.loc[ok, column], again.loc[ok, f"input_{column}"], rtol=0, atol=1e-8)
    assert (again.loc[ok, "max_closure_residual_mm"] < 1e-6).all()
    jac = run_json(capsys, "jacobian", "--input", str(tmp_path / "poses.csv"), "--output", str(tmp_path / "j.csv"))
    assert jac["unreachable"] == 1 and "j1_vx_rad_per_m" in jac["columns"] and "det_jx_m9" in jac["columns"]


def test_a_batch_needs_its_columns_and_an_output(capsys, tmp_path):
    (tmp_path / "bad.csv").write_text("x,y\n1,2\n")
    code, _, err = run(capsys, "ik", "--input", str(tmp_path / "bad.csv"), "--output", str(tmp_path / "o.csv"))
    assert code == 2 and "missing x_mm" in err
    code, _, err = run(capsys, "ik", "--input", str(tmp_path / "bad.csv"))
    assert code == 2 and "--output" in err
    code, _, err = run(capsys, "fk", "--input", str(tmp_path / "bad.csv"), "--theta", *"123456",
                       "--output", str(tmp_path / "o.csv"))
    assert code == 2 and "not allowed with argument --input" in err


def test_a_first_run_says_the_kernels_compile_once(tmp_path, monkeypatch):
    from rss6_pin.cli import compilation

    module = tmp_path / "demo_kernels.py"
    module.write_text("from numba import njit\n\n\n@njit(cache=True)\ndef twice(x):\n    return 2 * x\n")
    assert compilation.uncached_kernels([module]) == ["demo_kernels.twice"]
    (tmp_path / "__pycache__").mkdir()
    (tmp_path / "__pycache__" / f"demo_kernels.twice-4.py{sys.version_info.major}{sys.version_info.minor}.nbi"
     ).write_bytes(b"")
    assert compilation.uncached_kernels([module]) == []


def test_the_notice_reads_numbas_own_stamp_so_a_touched_source_still_counts_as_built(tmp_path, monkeypatch):
    """A real index (a demo kernel compiled in a subprocess into its folder's __pycache__): a source whose mtime
    changes but not its content (as a git checkout leaves it) still counts as built, as Numba then loads its cache;
    a source whose content changes does not."""
    import os
    import subprocess

    from rss6_pin.cli import compilation

    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    module = tmp_path / "demo_kernels.py"
    module.write_text("from numba import njit\n\n\n@njit(cache=True)\ndef twice(x):\n    return 2 * x\n")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    subprocess.run([sys.executable, "-c", "import demo_kernels; demo_kernels.twice(1.0)"], cwd=tmp_path,
                   env={**env, "PYTHONPATH": str(tmp_path)}, check=True)
    assert compilation.uncached_kernels([module]) == []
    later = module.stat().st_mtime + 100.0
    os.utime(module, (later, later))
    assert compilation.uncached_kernels([module]) == []
    module.write_text(module.read_text() + "# changed\n")
    assert compilation.uncached_kernels([module]) == ["demo_kernels.twice"]


def test_view_workspace_draws_at_most_max_points(capsys, tmp_path):
    import pandas as pd

    rng = np.random.default_rng(3)
    n = 50
    pd.DataFrame({"x_m": rng.uniform(-0.05, 0.05, n), "y_m": rng.uniform(-0.05, 0.05, n), "z_m": 0.17,
                  "roll_rad": 0.0, "pitch_rad": 0.0, "yaw_rad": 0.0, "reachable": True, "min_gamma_m2": 0.01,
                  "condition": rng.uniform(1.0, 9.0, n)}).to_parquet(tmp_path / "points.parquet")
    page = tmp_path / "cloud.html"
    code, _, err = run(capsys, "view", "--workspace", str(tmp_path), "--max-points", "10", "--html", str(page))
    assert code == 0, err
    assert "drawing at most 10 points" in err
    text = page.read_text()
    assert "50 of the 50 poses of the table reachable" in text and "(10 of them drawn, at random)" in text


def test_a_refused_folder_is_all_a_first_run_prints(capsys, monkeypatch):
    from rss6_pin.cli import compilation

    monkeypatch.setattr(compilation, "uncached_kernels", lambda modules=None: ["kernels.ik_kernel"])
    code = main(["model-error", "--quick", "--out", "/proc/rss6-nope/out", "--json"])
    record = json.loads(capsys.readouterr().err)
    assert code == 1 and record["error"] == "OutputError"
    monkeypatch.setattr(compilation, "announce_compilation", lambda: print("notice", file=sys.stderr))
    code = main(["model-error", "--quick", "--seed", "1", "--out", "/proc/rss6-nope/out"])
    assert code == 1 and "notice" not in capsys.readouterr().err


def test_a_broken_pipe_that_is_not_stdouts_is_an_error(capsys, monkeypatch):
    from rss6_pin.cli import geometry

    def broken(args, design):
        raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(geometry, "_run_ik", broken)
    code, _, err = run(capsys, "ik")
    assert code == 1 and err == "rss6: error: [Errno 32] Broken pipe\n"
