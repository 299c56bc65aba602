from ..errors import LoadError
def read(path, **options):
    raise LoadError(f"{path}: molecules not implemented yet")
