"""Errors of the user's input raised by modules that need torch, defined here without it.

`riskmonitor_ros.checkpoint` and `riskmonitor_ros.recipe` raise these (and re-export them), so
that the command line can name every user error before it knows whether a verb loads torch.
"""


class CheckpointError(Exception):
    """A checkpoint file that cannot be used; the message names the file and the reason."""


class RecipeError(ValueError):
    """The frames cannot make a checkpoint under this recipe (one line, for the user)."""
