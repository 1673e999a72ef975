"""Geometry shared by every stage: sample grids, rotated rasters and the one point-in-mesh (:mod:`.grid`:
``voxelize_mesh``, column parity on a lattice — every point the package tests is a voxel centre), volumes
(:mod:`.measure`) and the one manifold3d adapter (:mod:`.manifold`).
Rotations come from the lower layer (:func:`costmodel.mesh.cost.rotation_to_z`)."""
