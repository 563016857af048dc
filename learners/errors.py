"""The one error family of ``motorik.learners``."""
from motorik.errors import MotorikError

__all__ = ["LearnerError"]


class LearnerError(MotorikError):
    """Bad input to a learner: a wrong shape, an unknown option, a bad return value.

    Messages name the argument or field and what was expected. The CLI prints it as one line.
    """
