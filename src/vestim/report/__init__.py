"""One self-contained, interactive HTML report per job output (`vestim report`, the jobs' ``--report``)."""

from vestim.report.build import REPORT_NAME, REPORT_SUFFIX, build_report, report_path, write_report

__all__ = ["REPORT_NAME", "REPORT_SUFFIX", "build_report", "report_path", "write_report"]
