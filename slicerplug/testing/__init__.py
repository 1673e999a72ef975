"""Test oracles, not product code: :mod:`.synthetic` (shapes with a known exact 2-part pyramidal
decomposition, the paper's 2PD test) and :mod:`.pymeval` (an independent fine-grid pyramidality judge).
Used by the tests and benchmarks; the package itself never imports them."""
