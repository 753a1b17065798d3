"""Type stubs for the compiled core ``scppl._native`` (crates/scppl_py)."""

__version__: str
