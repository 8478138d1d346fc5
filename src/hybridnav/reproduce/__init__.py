"""Reproduce the seed papers' experiments into figures, data and an HTML report.

Each paper has a module ``hybridnav.reproduce.pNNN`` with ``reproduce(out_dir) -> PaperResult``;
:func:`reproduce_papers` runs the requested ones and writes ``index.html`` linking every figure
and a table of reported vs reproduced numbers.
"""

from hybridnav.reproduce._report import PAPERS, PaperResult, Report, Row, reproduce_papers, write_index

__all__ = ["PAPERS", "PaperResult", "Report", "Row", "reproduce_papers", "write_index"]
