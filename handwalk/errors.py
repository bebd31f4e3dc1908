"""Exceptions that handwalk raises for bad user input.

The CLI turns a :class:`UserInputError` into a one-line message and exit
code 2; everything else is a bug and keeps its traceback.
"""


class UserInputError(Exception):
    """Bad input from the user: a YAML typo, a bad value, a missing file."""


class ScenarioError(UserInputError):
    """A scenario file that cannot be loaded or fails validation."""
