"""dpwa: guided dialogue policy learning without adversarial learning in the loop (Li et al., 2020)."""

from dpwa_cli import threads as _threads  # noqa: F401  (first: one thread per numeric library)

__version__ = "0.1.0"
