"""The jobs that own an output folder, and the command line of a quick, tiny run of each (``{config}``: a sweep
config the test writes), shared by the tests that run every job (test_outputs, test_browser)."""

QUICK_JOBS = {
    "reproduce": ["reproduce", "--quick", "--workers", "1"],
    "model-error": ["model-error", "--quick", "--workers", "1"],
    "loads": ["loads", "--quick"],
    "workspace": ["workspace", "--quick", "--workers", "1"],
    "singularity": ["singularity", "--quick", "--workers", "1"],
    "design-sweep": ["design-sweep", "--quick", "--workers", "1", "--config", "{config}"],
}
