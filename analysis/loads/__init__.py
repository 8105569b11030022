"""Joint loads along the paper's experiments, their peaks and the static worst case
(:mod:`~rss6_pin.analysis.loads.job`)."""
