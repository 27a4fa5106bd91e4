"""colontwin's physics-free FMI 2.0 layer: field-block slaves over pythonfmu, the FMU builder, SSP packages.

* :mod:`colontwin.fmi.fields` - :class:`FieldSlave`, the base every adapter in ``fmus/`` subclasses;
* :mod:`colontwin.fmi.build` - build an FMU from a slave script, complete and validate its modelDescription;
* :mod:`colontwin.fmi.ssp` - write an SSP package (SystemStructure.ssd + FMUs) that OSP libcosim loads;
* :mod:`colontwin.fmi.lifecycle` - the fix of pythonfmu's exit-time heap corruption;
* :mod:`colontwin.fmi.blocks` - block components and their picklable factories;
* :mod:`colontwin.fmi.component` - :class:`ComponentSlave`, the FMU over a block component (``ranks``, ``worker``);
* :mod:`colontwin.fmi.remote`, :mod:`colontwin.fmi.worker` - a block component on an MPI worker group of its own;
* :mod:`colontwin.fmi.variables`, :mod:`colontwin.fmi.declarations`, :mod:`colontwin.fmi.access`,
  :mod:`colontwin.fmi.resources`, :mod:`colontwin.fmi.state` - FieldSlave's parts (variable types, declaring the
  interface, block-wise get/set, the packed resources, FMU state).

It imports nothing of the colon (a test checks): the twin's FMUs are described in ``colontwin.twin``.

Importing this package imports pythonfmu and numpy only (no dolfinx): a host can read it cheaply.
"""
