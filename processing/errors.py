"""The one exception type for bad input: it names the file (or key, or device) and the problem."""

from __future__ import annotations


class InputError(ValueError):
    """Bad input, reported to the user as a single line ``SOURCE: PROBLEM``."""

    def __init__(self, source: object, problem: str) -> None:
        self.source = str(source)
        self.problem = problem
        super().__init__(f"{self.source}: {problem}")
