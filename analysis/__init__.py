"""Analyses of the 6-RSS manipulator: model-error bounds, experiment reproduction."""
