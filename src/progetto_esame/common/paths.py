"""Where the package's data files are when the library runs from its source tree."""
import os

__all__ = ['package_path']

_ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', '..'))


def package_path(*parts: str) -> str:
    """A path under the package's root (the folder of package.xml): config/, urdf/, maps/."""
    return os.path.join(_ROOT, *parts)
