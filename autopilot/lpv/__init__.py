"""The quasi-LPV design model, its polytope, LMI gain synthesis, verification, schedule and cache."""
