"""The paper's experiments as one command, ``python -m eval.paper --budget smoke|small|paper``.

``plan`` turns a budget into cells of work (``eval.sweep``): training runs, evaluations and figures, each with a
stable id; ``cells`` holds the functions the cells run on workers; ``report`` writes the tables, figures and
``REPORT.md`` from the finished cells; ``reference`` holds the numbers quoted from the paper.
"""

from wildsim.eval.paper.reference import PAPER_BASELINE, PAPER_LEARNERS, PAPER_ROWS, PAPER_TRANSFER

__all__ = ["PAPER_BASELINE", "PAPER_LEARNERS", "PAPER_ROWS", "PAPER_TRANSFER"]
