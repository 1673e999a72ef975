"""Test oracles, not product code: :mod:`.synthetic` (shapes with a known exact 2-part pyramidal
decomposition, the paper's 2PD test), :mod:`.pymeval` (an independent fine-grid pyramidality judge) and
:mod:`.containment` (point-in-mesh for arbitrary points, independent of the package's lattice voxeliser).
Used by the tests and benchmarks; the package itself never imports them."""
