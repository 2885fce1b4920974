"""granchan's version, from the installed package's metadata (one place for everyone)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("granchan")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
