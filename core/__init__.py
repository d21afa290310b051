"""tensionfield: wrinkled and slack membranes with interchangeable approximants."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("tensionfield")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0+unknown"
