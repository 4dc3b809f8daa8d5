"""The report: figures of each stage, the content of ``results.json`` and the self-contained HTML page.

It reads results and never refits: :mod:`.content` (summary, force budget, ``results.json``),
:mod:`.html` (the page), and one module of figures per stage (:mod:`.cd`, :mod:`.contact`,
:mod:`.optics`, :mod:`.pump`). :mod:`.coverage` reads what the coverage studies of
``benchmarks/bench_coverage.py`` measured (``data/coverage.json``), which :mod:`.html_coverage` shows beside
each calibrated group.
"""
