"""Sweeps over poses and designs in resumable chunks: :mod:`~rss6_pin.analysis.sweeps.grid` and
:mod:`~rss6_pin.analysis.sweeps.chunks` on the one executor, the
workspace (:mod:`~rss6_pin.analysis.sweeps.workspace`), singularity (:mod:`~rss6_pin.analysis.sweeps.singularity`) and
design (:mod:`~rss6_pin.analysis.sweeps.design`) jobs, and their
files (:mod:`~rss6_pin.analysis.sweeps.outputs`)."""
