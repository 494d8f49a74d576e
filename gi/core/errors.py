"""The one error type users see.

Every failure a user can cause (a bad file, a bad setting, no OpenCL device) is raised as
`GiError` with a one-line message saying what is wrong and what to do. The CLI prints it and
exits non-zero; anything else escaping is a bug in gi.
"""


class GiError(Exception):
    """A user-facing error: the message is one line, ready to print."""


class SettingError(GiError):
    """A setting outside its range, named by its field as the library spells it
    (`BakeSettings.directions`); the CLI shows the flag that sets that field instead."""

    def __init__(self, field: str, value, requirement: str):
        self.field, self.value, self.requirement = field, value, requirement
        super().__init__(f"{field} = {value!r}: {requirement}")
