"""The paper's experiments on the exact plant: the runs (:mod:`.experiments`), their sensitivity
(:mod:`.sensitivity`), the feasible frequencies (:mod:`.feasibility`), the job (:mod:`.job`) and its report
(:mod:`.report`)."""
