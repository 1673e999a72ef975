"""Geometry shared by every stage: sample grids and rotated rasters (:mod:`.grid`), point-in-solid
(:mod:`.containment`), the one manifold3d adapter (:mod:`.manifold`) and frames / rotations
(:mod:`.frames`)."""
