"""Reproduction of the paper's section III: Tables I and II, Figs. 2-5 and three studies.

``reproduce(out_dir)`` runs every experiment (:mod:`.experiments`), writes its JSON files,
PNG figures (:mod:`.figures`) and ``report.md`` / ``report.html`` (:mod:`.report`).
"""

from tendonvib.reproduction.run import reproduce

__all__ = ["reproduce"]
