"""Shared test helpers, as fixtures (a test module never imports another)."""
from dataclasses import replace

import pytest

from slicerplug.input.shape import shape_from_mesh
from slicerplug.result import costcuts


def _ranked_costed_cuts(mesh, *, max_parts: int):
    """``mesh`` decomposed at 3000 samples (no BSP), its costed cuts, and the Result ranking them against
    the whole: (costed solutions, ranked Result)."""
    from slicerplug.app import slope_params
    from slicerplug.decompose.pipeline import Params, decompose
    from slicerplug.result.ranking import rank_result
    from slicerplug.result.summary import result_from_decomposition

    assert mesh.is_volume
    params = slope_params(Params(samples=3000, max_parts=max_parts, time_limit_s=2, bsp=False), 3)
    decomp = decompose(shape_from_mesh(mesh), params)
    found = costcuts.costed_cuts(decomp, mesh, max_parts=max_parts)
    whole = next(s for s in decomp.alternatives if s.part_count == 1)
    result = rank_result(result_from_decomposition(replace(decomp, alternatives=[whole, *found], best=whole),
                                                   params=params), mesh, jobs=1)
    return found, result


@pytest.fixture
def ranked_costed_cuts():
    """:func:`_ranked_costed_cuts`: a mesh's costed cuts and the Result ranking them against the whole."""
    return _ranked_costed_cuts
