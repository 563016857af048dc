"""The one error family of ``motorik.learners``."""

__all__ = ["LearnerError"]


class LearnerError(ValueError):
    """Bad input to a learner: a wrong shape, an unknown option, a bad return value.

    Messages name the argument or field and what was expected. The CLI prints
    errors with ``motorik_error = True`` as one line.
    """

    motorik_error = True
