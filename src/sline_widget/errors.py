"""The one exception type that bad input raises."""


class LoadError(ValueError):
    """A source could not be turned into structures.

    The message names the file (or the kind of in-memory source) and what is wrong with it.
    Raised before anything is added to a scene, so a failed ``Scene.add`` changes nothing.
    """
