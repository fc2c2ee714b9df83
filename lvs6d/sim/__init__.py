"""Real-to-sim: a tabletop scene (ground truth or predicted) as pure data, exported to MuJoCo
(MJCF) and URDF, with a MuJoCo settle check.

Modules: :mod:`~lvs6d.sim.scene` (the data), :mod:`~lvs6d.sim.materials` (densities and
friction), :mod:`~lvs6d.sim.collision` (convex decomposition and its coverage),
:mod:`~lvs6d.sim.mjcf` and :mod:`~lvs6d.sim.urdf` (writers), :mod:`~lvs6d.sim.export`
(meshes + writer), :mod:`~lvs6d.sim.settle` (MuJoCo check), :mod:`~lvs6d.sim.snapshot`
(offscreen picture), :mod:`~lvs6d.sim.predicted` (scenes from a predictions file).
"""
