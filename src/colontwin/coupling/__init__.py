"""Algorithm 1 (the staggered EP -> mechanics step per communication step H), written once, over two backends.

* :mod:`.loop` - the loop: components in order, block links, rollback and halving, timings (nothing of FMI or
  of the colon);
* :mod:`.fmpy_backend` - FMUs of an SSP package through fmpy; :mod:`.inprocess` - block components in process;
* :mod:`.recorder` - hrm.csv, radii.csv, summary.json, the maps; :mod:`.paraview` - the fields for ParaView
  (``--fields``);
* :mod:`.run` - the one run pipeline (plan -> components -> backend -> loop -> recorder -> summary);
  :mod:`.scene` - :func:`run_scene`: a scene through either backend (the coupled twin's plan), :mod:`.ep_scene` -
  ColonEP alone (its plan and recorder).
"""

from __future__ import annotations

from colontwin.coupling.loop import CoupledLoop, CouplingError, Link, Stats, StepFailed, StrongGroup
from colontwin.coupling.scene import run_scene

__all__ = ["CoupledLoop", "CouplingError", "Link", "StepFailed", "Stats", "StrongGroup", "run_scene"]
