"""colontwin: digital twin of colon electromechanics predicting high-resolution manometry (HRM).

Units everywhere: length cm, time s, stress and pressure kPa, potentials dimensionless (0..1), angles in degrees at
interfaces. Physics lives in the submodules (geometry, fibres, ep, mechanics, manometry, parameters); the staggered
Algorithm 1 and its two backends in ``colontwin.coupling``; the generic FMI plumbing in ``colontwin.fmi``; the twin's
block components, baked mesh and FMU/SSP specs in ``colontwin.twin`` (the adapters themselves live in ``fmus/``);
the command line in ``colontwin.cli``. docs/architecture.md draws the layers.
"""

__version__ = "0.1.0"
