"""Sweeps over poses and designs in resumable chunks: :mod:`.grid` and :mod:`.chunks` on the one executor, the
workspace (:mod:`.workspace`), singularity (:mod:`.singularity`) and design (:mod:`.design`) jobs, and their
files (:mod:`.outputs`)."""
