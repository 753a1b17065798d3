"""scppl: State-Corrected Predictive Preference Learning on uneven terrain.

A Rust simulator of a Clearpath Jackal on procedural terrain (``scppl._native``)
with a gymnasium front, an automated expert and five interactive imitation learners.
"""

from scppl import _native

__version__ = _native.__version__

__all__ = ["__version__"]
