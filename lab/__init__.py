"""motorik's lab: the proposal's studies, the application drivers and the test fixtures.

Not installed (like ``bench/``): run from a checkout, e.g. ``python -m lab.control`` (Table 4.1)
or ``python -m lab.learners viapoint``. Everything here uses motorik's public API; nothing in
the installed package imports it (tests/test_layering.py).
"""
