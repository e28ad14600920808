"""The report: performance and data profiles, figures and one self-contained HTML page.

Reads only the parquet store (robobench.bench.store); never runs a solver. Entry point:
:func:`build_report`; other modules add sections with :func:`register_section`.
"""

from robobench.report.build import ReportContext, build_report, register_section

__all__ = ["ReportContext", "build_report", "register_section"]
