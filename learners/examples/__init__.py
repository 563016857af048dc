"""Worked examples of ``motorik.learners`` on problems of one's own (``python -m
motorik.learners.examples.<name>``): :mod:`.point_mass` -- a 2-D point mass with a
two-action linear Gaussian policy, learned in action and in parameter space."""
