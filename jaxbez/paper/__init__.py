"""The paper's experiment: ``jaxbez paper``.

* `results`: `PaperConfig`, `SolverRun`,
  `PaperResult`;
* `run`: `run_paper` computes a result (solves, checks,
  analysis) and writes nothing;
* `columns`, `figures` and
  `report`: the files; `write_outputs` writes them all.

Examples:
    >>> from jaxbez.paper import PaperConfig, run_paper, write_outputs
    >>> result = run_paper(PaperConfig(runs=8))  # doctest: +SKIP
    >>> files = write_outputs("out/paper", result)  # doctest: +SKIP
"""

from jaxbez.paper.report import load_paths, write_outputs
from jaxbez.paper.results import PaperConfig, PaperResult, SolverRun
from jaxbez.paper.run import run_paper

__all__ = ["PaperConfig", "PaperResult", "SolverRun", "load_paths", "run_paper", "write_outputs"]
