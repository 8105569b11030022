"""A catalogue of named bad inputs: each one line, input → the typed error and the words its message must hold.

The kinds (README, "Reliability"): malformed values (text, booleans, ragged lists, wrong shapes), non-finite
values, values out of range, impossible designs, unreachable and singular poses, overflowing results, file
errors, and the command line.  Each entry must raise the project's own error (a subclass of ``Rss6Error``),
never a built-in error from deep inside NumPy or Pinocchio, a NaN or a hang.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from rss6_pin import Design, forward_kinematics, gamma, home_pose, inverse_kinematics, rpy, zyz
from rss6_pin.analysis.model_error.error_bounds import load_bounds
from rss6_pin.cli.app import main
from rss6_pin.controllers.base import PD
from rss6_pin.dynamics.decoupled import DecoupledModel
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.dynamics.single_link import linearize, single_link_torque
from rss6_pin.dynamics.urdf import urdf_string
from rss6_pin.errors import (
    AssemblyModeError,
    ConvergenceError,
    DesignError,
    InvalidInputError,
    OutputError,
    ResultRangeError,
    Rss6Error,
    SingularPoseError,
    UnreachablePoseError,
)
from rss6_pin.files import check_output_folder, write_file_set
from rss6_pin.kinematics.jacobian import jacobian, jacobian_inverse_rate, jacobian_rate, singularity_measures
from rss6_pin.kinematics.poses import PoseBox, sample_poses
from rss6_pin.kinematics.rotations import check_rotation, exp_so3, log_so3
from rss6_pin.kinematics.trajectory import SineTrajectory, joint_reference, paper_trajectory
from rss6_pin.sim.simulation import SimulationSettings, simulate

D = Design.paper()
HOME, EYE = home_pose(D)
#: A type II singular pose (σ_min/σ_max of J_x ≈ 1e-14, checked in :func:`test_the_type_ii_pose_is_singular`):
#: found by minimising σ_min(J_x)/σ_max(J_x) over the pose with Nelder-Mead from the yaw ≈ 74° edge of the
#: workspace (every Γ_i ≥ 3e-5 m² there, so it is reachable).  Offset from home [m] and roll, pitch, yaw [rad].
TYPE_II_OFFSET = np.array([3.4941862097536804e-06, 6.137976395563494e-05, -0.019992966973581393])
TYPE_II_RPY = (5.909869978405371e-05, 7.510680827230333e-05, 1.2928795912464839)
TYPE_II = (HOME + TYPE_II_OFFSET, rpy(*TYPE_II_RPY))
FAR = HOME + np.array([0.0, 0.0, 0.9])  # 0.9 m above home: no leg reaches
_EXACT: list[ExactModel] = []


def exact() -> ExactModel:
    if not _EXACT:
        _EXACT.append(ExactModel(D))
    return _EXACT[0]


def _replace(**kw):
    return lambda: dataclasses.replace(D, **kw)


def _angles(field: str, first: int, second: int):
    angles = list(getattr(D, field))
    angles[second] = angles[first] + 2 * np.pi
    return _replace(**{field: tuple(angles)})


def _toml(tmp, content: bytes):
    path = tmp / "design.toml"
    path.write_bytes(content)
    return lambda: Design.from_toml(path)


def _cli(*argv: str):
    def call():
        code = main(list(argv))
        if code:
            raise _Exit(code)
    return call


class _Exit(Exception):
    def __init__(self, code: int) -> None:
        self.code = code
        super().__init__(f"exit {code}")


#: (name, the call — a function of the pytest tmp_path —, the error type, words its message must hold)
CATALOGUE = [
    # -------------------------------------------------------------------- designs
    ("negative length", lambda t: _replace(l1=-0.08), DesignError, "'l1' = -0.08: must be > 0"),
    ("length as text", lambda t: _replace(l1="0.08"), DesignError, "must be a number"),
    ("length as bool", lambda t: _replace(l2=True), DesignError, "must be a number"),
    ("NaN mass", lambda t: _replace(m_p=float("nan")), DesignError, "must be finite"),
    ("infinite radius", lambda t: _replace(r_b=float("inf")), DesignError, "must be finite"),
    ("overflowing mass", lambda t: _replace(m_p=1e308), DesignError, "would overflow or vanish"),
    ("vanishing length", lambda t: _replace(l1=1e-40), DesignError, "would overflow or vanish"),
    ("five offsets", lambda t: _replace(lambda_b=(0.0,) * 5), DesignError, "exactly 6 values, got 5"),
    ("scalar offsets", lambda t: _replace(lambda_p=0.5), DesignError, "exactly 6 values"),
    ("coincident motors", lambda t: _angles("lambda_b", 0, 1), DesignError, "legs 1 and 2 coincide"),
    ("coincident platform joints", lambda t: _angles("lambda_p", 2, 5), DesignError, "legs 3 and 6 coincide"),
    ("legs of unequal reach", lambda t: _replace(lambda_p=(0.6, 1.2, 2.7, 3.3, 4.8, 5.3)), DesignError,
     "no home pose"),
    ("couplers too short", lambda t: _replace(l2=0.1), DesignError, "shorter couplers cannot assemble"),
    ("singular at home", lambda t: _replace(lambda_p=D.lambda_b, r_p=D.r_b + D.l1), DesignError,
     "not held at home"),
    ("fractional teeth", lambda t: _replace(rotor_teeth=2.5), DesignError, "positive integer"),
    ("negative payload", lambda t: _replace(payload_mass=-1.0), DesignError, "must be >= 0"),
    ("two-vector payload offset", lambda t: _replace(payload_offset=(0.0, 0.0)), DesignError, "exactly 3"),
    ("TOML not UTF-8", lambda t: _toml(t, b"l1 = 0.08 # \xff\xfe\n"), DesignError, "not UTF-8"),
    ("TOML syntax error", lambda t: _toml(t, b"l1 = = 0.08\n"), DesignError, "not valid TOML"),
    ("TOML unknown key", lambda t: _toml(t, b"l3 = 0.08\n"), DesignError, "unknown key"),
    ("TOML string value", lambda t: _toml(t, b'l1 = "long"\n'), DesignError, "must be a number"),
    # ---------------------------------------------------------------- rotations
    ("NaN roll", lambda t: lambda: rpy(np.nan, 0, 0), InvalidInputError, "roll_rad"),
    ("text pitch", lambda t: lambda: rpy(0, "up", 0), InvalidInputError, "must be numeric"),
    ("infinite Euler angle", lambda t: lambda: zyz(0, np.inf, 0), InvalidInputError, "theta_rad"),
    ("scaled rotation", lambda t: lambda: check_rotation(2 * np.eye(3)), InvalidInputError, "is not a rotation"),
    ("3x4 rotation", lambda t: lambda: check_rotation(np.zeros((3, 4))), InvalidInputError, "shape (3, 3)"),
    ("NaN rotation vector", lambda t: lambda: exp_so3([np.nan, 0, 0]), InvalidInputError, "rotation_vector"),
    ("2-vector rotation vector", lambda t: lambda: exp_so3([0.1, 0.2]), InvalidInputError, "shape (..., 3)"),
    ("log of a NaN matrix", lambda t: lambda: log_so3(np.full((3, 3), np.nan)), InvalidInputError, "finite"),
    # -------------------------------------------------------------- kinematics
    ("unreachable pose", lambda t: lambda: inverse_kinematics(D, FAR, EYE), UnreachablePoseError,
     "leg 1: Γ ="),
    ("unreachable pose in a batch", lambda t: lambda: inverse_kinematics(D, [HOME, FAR], [EYE, EYE]),
     UnreachablePoseError, "pose 1: leg"),
    ("position as text", lambda t: lambda: inverse_kinematics(D, "home", EYE), InvalidInputError,
     "position"),
    ("ragged positions", lambda t: lambda: inverse_kinematics(D, [[0, 0, 0.17], [0, 0]], EYE),
     InvalidInputError, "ragged"),
    ("4-vector position", lambda t: lambda: inverse_kinematics(D, np.zeros(4), EYE), InvalidInputError,
     "shape (3,) or (N, 3)"),
    ("NaN position", lambda t: lambda: inverse_kinematics(D, [0, np.nan, 0.17], EYE), InvalidInputError,
     "must be finite"),
    ("boolean branch", lambda t: lambda: inverse_kinematics(D, HOME, EYE, branch=True), InvalidInputError,
     "integer -1 or +1"),
    ("zero branch", lambda t: lambda: inverse_kinematics(D, HOME, EYE, branch=0), InvalidInputError,
     "integer -1 or +1"),
    ("a name for a design", lambda t: lambda: inverse_kinematics("paper", HOME, EYE), InvalidInputError,
     "must be a rss6_pin.Design"),
    ("poses and rotations of different counts", lambda t: lambda: gamma(D, np.tile(HOME, (2, 1)),
                                                                        np.tile(EYE, (3, 1, 1))),
     InvalidInputError, "holds 2 poses but rotation holds 3"),
    ("five motor angles", lambda t: lambda: forward_kinematics(D, np.zeros(5)), InvalidInputError,
     "shape (6,) or (N, 6)"),
    ("negative iteration count", lambda t: lambda: forward_kinematics(D, np.zeros(6), max_iterations=-1),
     InvalidInputError, "integer >= 0"),
    ("negative tolerance", lambda t: lambda: forward_kinematics(D, np.zeros(6), tol_m=-1.0), InvalidInputError,
     "tol_m = -1.0: must be finite and > 0"),
    ("guess without rotation", lambda t: lambda: forward_kinematics(D, np.zeros(6), guess=(HOME,)),
     InvalidInputError, "pair (position, rotation)"),
    ("no iteration allowed", lambda t: lambda: forward_kinematics(D, np.full(6, 0.3), max_iterations=0),
     ConvergenceError, "did not converge"),
    ("other assembly mode", lambda t: lambda: forward_kinematics(D, np.zeros(6), branch=1), AssemblyModeError,
     "other elbow branch"),
    # ---------------------------------------------------------------- Jacobians
    ("Jacobian of an unreachable pose", lambda t: lambda: jacobian(D, FAR, EYE), UnreachablePoseError,
     "out of reach"),
    ("5-vector twist", lambda t: lambda: jacobian_rate(D, HOME, EYE, np.zeros(5)), InvalidInputError,
     "shape (6,) or (N, 6)"),
    ("NaN twist", lambda t: lambda: jacobian_rate(D, HOME, EYE, np.full(6, np.nan)), InvalidInputError,
     "must be finite"),
    ("inverse at a type II pose", lambda t: lambda: jacobian_inverse_rate(D, *TYPE_II, np.zeros(6)),
     SingularPoseError, "type II"),
    ("negative characteristic length", lambda t: lambda: singularity_measures(D, HOME, EYE, length_m=-0.1),
     InvalidInputError, "length_m"),
    # ------------------------------------------------------------- exact model
    ("exact model of a name", lambda t: lambda: ExactModel("paper"), InvalidInputError, "must be a rss6_pin"),
    ("inverse dynamics at a type II pose", lambda t: lambda: exact().inverse_dynamics(*TYPE_II, np.zeros(6),
                                                                                      np.zeros(6)),
     SingularPoseError, "condition number"),
    ("forward dynamics at a type II pose", lambda t: lambda: exact().forward_dynamics(*TYPE_II, np.zeros(6),
                                                                                      np.zeros(6)),
     SingularPoseError, "type II"),
    ("NaN platform acceleration", lambda t: lambda: exact().inverse_dynamics(HOME, EYE, np.zeros(6),
                                                                             [0, 0, np.nan, 0, 0, 0]),
     InvalidInputError, "twist_dot"),
    ("overflowing twist", lambda t: lambda: exact().inverse_dynamics(HOME, EYE, np.full(6, 1e200),
                                                                     np.zeros(6)),
     ResultRangeError, "overflows"),
    ("overflowing torque", lambda t: lambda: exact().forward_dynamics(HOME, EYE, np.zeros(6), np.full(6, 1e308)),
     ResultRangeError, "overflows"),
    ("five torques", lambda t: lambda: exact().forward_dynamics(HOME, EYE, np.zeros(6), np.zeros(5)),
     InvalidInputError, "tau"),
    ("motor angles as text", lambda t: lambda: exact().motor_dynamics("zero", np.zeros(6)), InvalidInputError,
     "theta_rad"),
    ("assembly of an unreachable pose", lambda t: lambda: exact().assemble(FAR, EYE), UnreachablePoseError,
     "out of reach"),
    ("twist as text", lambda t: lambda: exact().assemble(HOME, EYE, "still"), InvalidInputError, "twist"),
    # --------------------------------------------------------- decoupled model
    ("unknown variant", lambda t: lambda: DecoupledModel(D, "exact"), InvalidInputError, "must be one of"),
    ("decoupled model of a name", lambda t: lambda: DecoupledModel("paper"), InvalidInputError, "Design"),
    ("pose that does not close", lambda t: lambda: DecoupledModel(D).evaluate(np.zeros(6), np.zeros(6),
                                                                             pose=(HOME + 0.001, EYE)),
     InvalidInputError, "does not close the legs"),
    # -------------------------------------------------------------- trajectories
    ("zero frequency", lambda t: lambda: SineTrajectory(frequency_rad_s=0.0), InvalidInputError, "> 0"),
    ("two amplitudes", lambda t: lambda: SineTrajectory((0.01, 0.01)), InvalidInputError, "three finite"),
    ("NaN sample time", lambda t: lambda: SineTrajectory().sample(D, [0.0, np.nan]), InvalidInputError,
     "time_s"),
    ("joint references of a list", lambda t: lambda: joint_reference(D, [0.0, 1.0]), InvalidInputError,
     "PoseSamples"),
    ("unknown case", lambda t: lambda: paper_trajectory("III", "translation"), InvalidInputError, "'I' or 'II'"),
    ("unknown path", lambda t: lambda: paper_trajectory("I", "spin"), InvalidInputError, "translation"),
    # -------------------------------------------------------------- workspace
    ("reversed box", lambda t: lambda: PoseBox(((0.01, -0.01), (0, 0), (0, 0))), InvalidInputError, "reversed"),
    ("no samples", lambda t: lambda: sample_poses(D, PoseBox(), 0, np.random.default_rng(0)), InvalidInputError,
     ">= 1"),
    ("box out of reach", lambda t: lambda: sample_poses(D, PoseBox(((0.5, 0.6), (0, 0), (0, 0))), 4,
                                                       np.random.default_rng(0), max_draws=3),
     InvalidInputError, "holds no reachable pose"),
    # -------------------------------------------------------------- small models
    ("single-link angle as text", lambda t: lambda: single_link_torque(D, "a", 0.0, 0.0), InvalidInputError,
     "theta_rad"),
    ("two operating angles", lambda t: lambda: linearize(D, [0.0, 1.0]), InvalidInputError, "scalar"),
    ("URDF with a ball joint", lambda t: lambda: urdf_string(D, "ball"), InvalidInputError, "'universal'"),
    # ------------------------------------------------------------------ the closed loop
    ("NaN divergence limit", lambda t: lambda: SimulationSettings(max_error_rad=np.nan), InvalidInputError,
     "max_error_rad"),
    ("negative closure limit", lambda t: lambda: SimulationSettings(closure_limit_m=-1.0), InvalidInputError,
     "closure_limit_m"),
    ("no reference samples", lambda t: lambda: simulate(D, PD(1.0, 0.01), joint_reference(
        D, SineTrajectory().sample(D, np.zeros(0)))), InvalidInputError, "at least one sample"),
    ("references as a list", lambda t: lambda: simulate(D, PD(1.0, 0.01), [1, 2, 3]), InvalidInputError,
     "JointReferences"),
    ("plant as a name", lambda t: lambda: simulate("paper", PD(1.0, 0.01), _references()), InvalidInputError,
     "plant_design"),
    ("controller of another rate", lambda t: lambda: simulate(D, PD(1.0, 0.01, sample_time_s=2e-3), _references()),
     InvalidInputError, "must equal the simulation's sample time"),
    ("controller giving five torques", lambda t: lambda: simulate(D, _Returning(np.zeros(5)), _references()),
     InvalidInputError, "controller output"),
    ("controller giving NaN", lambda t: lambda: simulate(D, _Returning(np.full(6, np.nan)), _references()),
     InvalidInputError, "must be finite"),
    ("not a controller", lambda t: lambda: simulate(D, object(), _references()), InvalidInputError,
     "rss6_pin.sim.control.Controller"),
    # ------------------------------------------------------------------ files
    ("output over other files", lambda t: _foreign_folder(t), OutputError, "did not write"),
    ("output where a file is", lambda t: _file_as_folder(t), OutputError, "is a file"),
    ("bounds file holding NaN", lambda t: _bounds_file(t, [float("nan")] * 6), InvalidInputError,
     "six finite bounds"),
    ("bounds file of five joints", lambda t: _bounds_file(t, [0.1] * 5), InvalidInputError, "six finite bounds"),
    # --------------------------------------------------------- command line (exit codes)
    ("CLI NaN offset", lambda t: _cli("ik", "--offset", "0", "0", "nan"), _Exit, "exit 2"),
    ("CLI three motor angles", lambda t: _cli("fk", "--theta", "1", "2", "3"), _Exit, "exit 2"),
    ("CLI missing design file", lambda t: _cli("ik", "--design", str(t / "none.toml")), _Exit, "exit 2"),
    ("CLI design file not UTF-8", lambda t: _cli_bad_design(t), _Exit, "exit 2"),
    ("CLI unwritable output", lambda t: _cli("model-error", "--quick", "--out", "/proc/rss6-nope/out"), _Exit,
     "exit 1"),
    ("CLI negative length", lambda t: _cli("jacobian", "--length", "-5"), _Exit, "exit 2"),
    ("CLI output in a missing folder", lambda t: _cli("urdf", "--out", str(t / "no" / "rss6.urdf")), _Exit,
     "exit 2"),
    ("CLI unreachable pose", lambda t: _cli("ik", "--offset", "0", "0", "900"), _Exit, "exit 2"),
]


class _Returning:
    """A controller that returns a fixed (possibly malformed) output."""

    name, sample_time_s = "fixed", 1e-3

    def __init__(self, output) -> None:
        self.output = output

    def reset(self) -> None:
        pass

    def __call__(self, measurement, reference):
        return self.output


def _references():
    return joint_reference(D, paper_trajectory("I", "translation").sample(D, np.arange(0.0, 0.005, 1e-3)))


def _bounds_file(tmp, values):
    region = {"position_box_m": [[0, 0]] * 3, "rpy_box_rad": [[0, 0]] * 3, "twist_max": [0] * 6,
              "twist_dot_max": [0] * 6, "payload_mass_range_kg": [0, 0]}
    path = tmp / "bounds.json"
    path.write_text(json.dumps({"variant": "paper", "region": region, "F_per_joint_nm": values,
                                "worst_case": {"per_joint": []}}))
    return lambda: load_bounds(path)


def _foreign_folder(tmp):
    (tmp / "mine").mkdir()
    (tmp / "mine" / "notes.txt").write_text("keep")
    return lambda: write_file_set(tmp / "mine", {"report.md": "x"}, "loads")


def _file_as_folder(tmp):
    (tmp / "a-file").write_text("x")
    return lambda: check_output_folder(tmp / "a-file", "loads")


def _cli_bad_design(tmp):
    path = tmp / "bad.toml"
    path.write_bytes(b"\xff\xfe l1 = 1\n")
    return _cli("ik", "--design", str(path))


def test_the_catalogue_is_large_and_named_uniquely():
    names = [entry[0] for entry in CATALOGUE]
    assert len(names) >= 60 and len(set(names)) == len(names)


def test_the_type_ii_pose_is_singular():
    """The pose of the type II entries is reachable and J_x is singular there to rounding (σ ratio < 1e-9)."""
    from rss6_pin.kinematics.jacobian import jacobian_x

    assert gamma(D, *TYPE_II).min() > 1e-5
    s = np.linalg.svd(jacobian_x(D, *TYPE_II), compute_uv=False)
    assert s[-1] / s[0] < 1e-9


@pytest.mark.parametrize(("name", "make", "error", "words"), CATALOGUE, ids=[c[0] for c in CATALOGUE])
def test_a_bad_input_gets_a_clear_typed_error(tmp_path, capsys, name, make, error, words):
    call = make(tmp_path)
    with pytest.raises(error) as info:
        call()
    assert words in str(info.value), str(info.value)
    if error is _Exit:
        err = capsys.readouterr().err
        lines = err.strip().splitlines()
        assert lines[-1].startswith("rss6: error: ") and "Traceback" not in err and len(lines) <= 6, err
    else:
        assert isinstance(info.value, Rss6Error)
        record = info.value.to_dict()
        assert record["field"] and record["rule"] and json.dumps(record, allow_nan=False)


def test_cli_errors_as_json_on_stderr(capsys):
    code = main(["ik", "--offset", "0", "0", "900", "--json"])
    record = json.loads(capsys.readouterr().err)
    assert code == 2 and record["exit_code"] == 2
    assert record["error"] == "UnreachablePoseError" and record["field"] == "pose" and "Γ_i >= 0" in record["rule"]
    code = main(["fk", "--theta", "1", "--json"])
    record = json.loads(capsys.readouterr().err)
    assert code == 2 and record["error"] == "UsageError" and "expected 6" in record["rule"]
    code = main(["model-error", "--quick", "--out", "/proc/rss6-nope/out", "--json"])
    record = json.loads(capsys.readouterr().err)
    assert code == 1 and record["error"] == "OutputError" and record["field"] == "out"
