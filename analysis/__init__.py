"""The jobs of the workbench on the 6-RSS manipulator, installed as ``rss6_pin.analysis``.

Every job is ``run_<job>(out, design, settings, executor=None) -> <Job>Summary``: it writes a folder and returns
a frozen record of the files it wrote and its headline numbers (its strict JSON form is
:func:`rss6_pin.records.as_dict`); each settings record has its ``FULL`` and ``QUICK`` presets.  The folder is
owned by its job (:mod:`rss6_pin.files`): a job writes only into an empty folder or one it wrote, replaces only
the files of its own previous set, and refuses a folder another job owns, naming it.

- :mod:`~rss6_pin.analysis.executor`: the one executor (in this process, a local process pool or Dask) with
  progress and a clean stop on SIGINT and SIGTERM, serving every job below;
- :mod:`~rss6_pin.analysis.report`, :mod:`~rss6_pin.analysis.figures`: the report document (Markdown, HTML,
  index page) and the figure back-end;
- :mod:`~rss6_pin.analysis.model_error`: bounds F_i of the decoupled model's torque error (Eqs. 36-37),
  :func:`~rss6_pin.analysis.model_error.job.run_model_error`;
- :mod:`~rss6_pin.analysis.reproduction`: the paper's experiments on the exact plant, their sensitivity, the
  latency fit and its predictions, :func:`~rss6_pin.analysis.reproduction.job.run_reproduce`;
- :mod:`~rss6_pin.analysis.loads`: joint loads along the experiments and the static worst case,
  :func:`~rss6_pin.analysis.loads.job.run_loads`;
- :mod:`~rss6_pin.analysis.sweeps`: workspaces, singularities and design sweeps in resumable chunks,
  :func:`~rss6_pin.analysis.sweeps.workspace.run_workspace`,
  :func:`~rss6_pin.analysis.sweeps.singularity.run_singularity`,
  :func:`~rss6_pin.analysis.sweeps.design.run_design_sweep`.
"""
