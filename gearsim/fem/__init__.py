"""Open finite-element cross-check of the stiffness model (issue 7; optional extra ``[fem]``).

A 2D linear-elastic model of the whole gear (or a sector), meshed by gmsh from the same geometry as
the analytical model, solved with quadratic triangles by scikit-fem, loaded along the line of action
over a sweep of contact positions: its tooth + body compliance, the deflection of the neighbouring
teeth (structural coupling) and the effect of a crack cut into the mesh are compared with
:mod:`gearsim.tooth`, :mod:`gearsim.body` and :mod:`gearsim.faulty_tooth`. See ``docs/fem.md``.

scikit-fem and gmsh are imported only when a mesh is made or a model solved, so this package
imports without them (``pip install gearsim[fem]`` installs them).

Examples
--------
>>> import gearsim
>>> from gearsim.fem import tooth_sweep, sweep_summary      # doctest: +SKIP
>>> s = tooth_sweep(gearsim.preset("seed_dynamics"), "pinion", points=5)   # doctest: +SKIP
>>> sweep_summary([s])["classic"]["mean_rel_diff"]          # doctest: +SKIP
"""

from .check import ToothSweep, crack_summary, hertz_half_width, sweep_summary, tooth_sweep
from .report import write_fem_report
from .sector import GearMesh, mesh_gear
from .solver import PLANE_STATES, CantileverCheck, PlaneElasticModel, cantilever_check

__all__ = ["ToothSweep", "tooth_sweep", "sweep_summary", "crack_summary", "hertz_half_width",
           "GearMesh", "mesh_gear", "PlaneElasticModel", "PLANE_STATES", "cantilever_check",
           "CantileverCheck", "write_fem_report"]
