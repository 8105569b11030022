"""The paper's experiments on the exact plant: the runs (:mod:`~rss6_pin.analysis.reproduction.experiments`), their
sensitivity (:mod:`~rss6_pin.analysis.reproduction.sensitivity`), the feasible frequencies
(:mod:`~rss6_pin.analysis.reproduction.feasibility`), the retuned SMCs (:mod:`~rss6_pin.analysis.reproduction.retune`,
:mod:`~rss6_pin.analysis.reproduction.retune_report`), the job (:mod:`~rss6_pin.analysis.reproduction.job`) and its
report (:mod:`~rss6_pin.analysis.reproduction.report`)."""
