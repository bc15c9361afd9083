"""``funnel-mj`` command line (click): list, run, compare, report, bench, sweep, sweep-table,
feasibility, benchmark.

Exit codes: 0 all bounds hold, 1 a bound failed (or the simulation diverged), 2 bad input,
130 interrupted (Ctrl-C or SIGTERM).
"""

from __future__ import annotations

from . import benchmark as benchmark  # registers benchmark
from . import runs as runs  # registers run, compare
from . import tools as tools  # registers report, bench, sweep, feasibility, sweep-table
from .group import main as main
