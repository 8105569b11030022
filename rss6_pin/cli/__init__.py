"""The ``rss6`` command line (console script ``rss6 = "rss6_pin.cli:main"``).

Commands, by family (one module each)::

    geometry (rss6_pin.cli.geometry)
    rss6 ik        [pose] [--json]      motor angles θ_i and reachability Γ_i of a pose
    rss6 fk        --theta T1 .. T6     platform pose from motor angles (Newton, closure residual)
    rss6 jacobian  [pose] [--json]      J of Eq. (11), det J_q, det J_x, condition number
    rss6 ik | fk | jacobian --input FILE --output FILE
                                        the same over every row of a CSV or Parquet table (rss6_pin.cli.batch)

    the machine drawn or exported (rss6_pin.cli.view)
    rss6 view      --html FILE | --png FILE [--check | --trajectory | --run | --workspace | --live]
                                        framed meshcat scenes, closure checks, replays, sliders
    rss6 urdf      [--out PATH]         open-tree URDF of the design
    rss6 export-mjcf --out FILE.xml     the mechanism for MuJoCo

    the paper's jobs (rss6_pin.cli.jobs)
    rss6 model-error --out DIR [--quick]  bounds F_i of the decoupled model's torque error, and a report
    rss6 reproduce --out DIR [--quick]  the paper's experiments on the exact plant (the main job)
    rss6 loads     --out DIR [--quick]  joint loads along the paper's experiments, peaks, static worst case

    sweeps, resumable from their chunks (rss6_pin.cli.sweeps)
    rss6 workspace --out DIR [--quick]  position, orientation and dexterous workspaces, GCI, holding torque
    rss6 singularity --out DIR [--quick]  type I / II maps, nearest type II, singularity-free ball
    rss6 design-sweep --config FILE.toml --out DIR  Design fields varied over ranges, Pareto front

where ``[pose]`` is ``--position X Y Z`` (world frame, mm) or ``--offset DX DY DZ`` (from home, mm),
and ``--rpy ROLL PITCH YAW`` or ``--zyz PHI THETA PSI`` (degrees).  Every command takes
``--design FILE.toml`` (a file written by :meth:`rss6_pin.Design.to_toml`), ``--payload KG`` and
``--json`` (one JSON object on stdout, the command's summary record with the files it wrote, and nothing
else; errors as one JSON object on stderr); the jobs that
run tasks in parallel (model-error, reproduce and the sweeps) take ``--workers N`` and ``--scheduler ADDRESS``
(:func:`rss6_pin.cli.arguments.add_executor_arguments`).

The parser and :func:`main` live in :mod:`rss6_pin.cli.app`, the shared argument types and helpers in
:mod:`rss6_pin.cli.arguments`.
"""

from .app import main

__all__ = ["main"]
