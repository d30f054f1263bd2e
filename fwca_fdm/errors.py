"""Input errors: one line naming the file, the key and the problem."""
from __future__ import annotations


class InputError(ValueError):
    """Bad user input (scenario, parameter, aircraft).

    Parameters
    ----------
    problem : str
        What is wrong, in a few words.
    key : str or None
        Dotted key of the offending entry, e.g. ``"uav[1].heading_deg"``.
    file : str or None
        File the entry came from.
    """

    def __init__(self, problem: str, *, key: str | None = None, file: str | None = None):
        self.problem = problem
        self.key = key
        self.file = file
        super().__init__(str(self))

    def __str__(self) -> str:
        parts = [p for p in (self.file, self.key) if p]
        return ": ".join(parts + [self.problem])

    def at(self, *, key: str | None = None, file: str | None = None) -> "InputError":
        """Return a copy with the key prefixed / the file set."""
        new_key = self.key
        if key:
            new_key = f"{key}.{self.key}" if self.key else key
        return InputError(self.problem, key=new_key, file=file or self.file)
