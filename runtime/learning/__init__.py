"""motorik.runtime.learning: skills as `motorik.learners.Episodes` (skill environments for learners)."""
