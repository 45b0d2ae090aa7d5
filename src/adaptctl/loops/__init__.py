"""Assemblies of components into closed loops for the documents' designs.

:class:`KhalilLoop` is Khalil's certainty-equivalence adaptive loop with a high-gain observer
(Lecture 4). Each assembly checks its design's structural assumptions and hands the
components to the generic :class:`adaptctl.sim.ClosedLoop`.
"""

from adaptctl.loops.khalil import KhalilLoop

__all__ = ["KhalilLoop"]
