"""Geometry shared by every stage: sample grids and rotated rasters (:mod:`.grid`), point-in-mesh
(:mod:`.containment`), volumes (:mod:`.measure`) and the one manifold3d adapter (:mod:`.manifold`).
Rotations come from the lower layer (:func:`costmodel.mesh.cost.rotation_to_z`)."""
