"""Bounds on the decoupled model's torque error over a region (Eqs. 36-37): the job in
:mod:`~rss6_pin.analysis.model_error.job`, its region,
error terms, search, comparison and report in the modules it lists."""
