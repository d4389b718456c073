"""pegexp: the shared-control peg-in-hole experiment of Owan, Garbini and Devasia, simulated."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("pegexp")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
