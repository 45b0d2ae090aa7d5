"""Self-contained HTML reports of sweeps and runs (``adaptctl report DIR``)."""

from adaptctl.report.html import write_report

__all__ = ["write_report"]
