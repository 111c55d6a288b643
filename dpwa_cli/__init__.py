"""dpwa: guided dialogue policy learning without adversarial learning in the loop (Li et al., 2020)."""

__version__ = "0.1.0"
