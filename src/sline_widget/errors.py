"""The one exception type that bad input raises, and the warning about mixed units."""


class LoadError(ValueError):
    """A source could not be turned into structures.

    The message names the file (or the kind of in-memory source) and what is wrong with it.
    Raised before anything is added to a scene, so a failed ``Scene.add`` changes nothing.
    """


class UnitsWarning(UserWarning):
    """A scene holds structures whose sizes differ by more than `MIXED_UNITS` times, most likely meshes in
    different units (an organ in metres, a protein in ångström); ``Scene.add(..., scale=)`` converts one."""


MIXED_UNITS = 100.0
