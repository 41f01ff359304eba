"""One exception type for every problem a user can fix (bad task, bad file, bad value).

The CLI turns a :class:`LerpError` into a single ``lerp: error: ...`` line and exit code 2;
anything else is a bug and keeps its traceback.
"""


class LerpError(Exception):
    """A problem with the user's input, named in one sentence."""
