"""The one small exception hierarchy of wbc.

Every error the library raises on purpose derives from :class:`WbcError`; the CLI turns
:class:`InputError` into exit status 2 and any other :class:`WbcError` into exit status 1,
each as a one-line message without a traceback.
"""


class WbcError(Exception):
    """Base class of every error wbc raises on purpose."""


class InputError(WbcError, ValueError):
    """A value given by the user (file, flag, argument) is not what was expected."""


class ModelError(InputError):
    """A robot description lacks something wbc needs (a foot frame, a camera, a joint)."""


class CameraError(InputError):
    """A camera cannot see a point (behind it, Z <= 0) or has invalid intrinsics."""


class SolverError(WbcError):
    """A solver failed at run time (a non-finite command, a backend that is not there)."""


class WbcWarning(UserWarning):
    """Something a run does that its user may not expect (the closed form leaving inequality
    tasks out); the CLI shows each as one `wbc: note: ...` line."""
