"""``colontwin sweep``: many ``colontwin run``s on Dask distributed, on a laptop or a cluster, and one table.

``colontwin sweep SCENE... [--grid SECTION.KEY=V1,V2 ...] [--set ...]`` runs every scene at every point of the
Cartesian grid (:mod:`~colontwin.sweep.grid`: the runs, named by their values, each validated before anything is
submitted; a patch run's healthy reference), one Dask task per run (:mod:`~colontwin.sweep.task`: each a
``colontwin run`` in its own process) on a ``LocalCluster``, a running scheduler, or Slurm/PBS through dask-jobqueue
(:mod:`~colontwin.sweep.cluster`, which also resubmits runs lost with their worker). The sweep folder's
``sweep.json`` (:mod:`~colontwin.sweep.manifest`) records what was submitted and what finished, so
``colontwin sweep --resume DIR`` runs only the rest, each from its checkpoint where it has one
(:mod:`~colontwin.sweep.runner`). ``DIR/sweep.md`` and ``DIR/sweep.png`` (:mod:`~colontwin.sweep.report`): one row
per run and the metric over the grid. Design: docs/model/scenes.md, Sweeps.
"""

from colontwin.sweep.cluster import ClusterOptions
from colontwin.sweep.errors import SweepError
from colontwin.sweep.runner import resume, start

__all__ = ["ClusterOptions", "SweepError", "resume", "start"]
