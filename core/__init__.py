"""tensionfield: wrinkled and slack membranes with interchangeable approximants."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("tensionfield")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0+unknown"

from .api import example_path, run  # noqa: E402
from .config import load_config  # noqa: E402

__all__ = ["run", "load_config", "example_path", "__version__"]
