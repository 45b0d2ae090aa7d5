"""Bridges to other control libraries (optional dependencies, imported on use).

- :mod:`adaptctl.interop.control`: python-control (``pip install adaptctl[control]``).
"""
