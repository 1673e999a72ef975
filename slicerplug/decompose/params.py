"""The pipeline's options (:class:`Params`, the paper's n, m, k, y*; §5 "Parameters") and the cover
method, apart from :mod:`.pipeline` so that building a command line (its defaults, its choices) does not
import the engine."""
from __future__ import annotations

from dataclasses import dataclass

from costmodel.options import Choice

__all__ = ["Method", "Params"]


class Method(Choice):
    EXACT = "exact"
    GREEDY = "greedy"


@dataclass(frozen=True)
class Params:
    """Pipeline options (the paper's n, m, k, y*; §5 "Parameters")."""

    samples: int | None = None  # n; None: 5000 in 2D, 10000 voxels in 3D (see :func:`default_samples`)
    directions: int | None = None  # m; None: 36 in 2D, 64 in 3D
    threshold: float | None = None  # y*; None: from 0.95 down by 0.05 until a cover exists
    max_parts: int = 8
    method: Method = Method.EXACT
    overlap: bool = False
    time_limit_s: float = 10.0  # per CP-SAT solve, in its deterministic time (cover._solve)
    seed: int = 0
    k_spread: int = 5
    # §4.1 sharpening (voting.sharpen): base directions kept (the most concentrated votes) and the
    # least vote share of a kept base; §4.3: a block carries an up-vector when one kept base's maximal
    # pyramidal part along it holds >= block_up_share of the block (candidates.block_up_vectors)
    sharpen_directions: int = 4
    base_share: float = 0.1
    block_up_share: float = 0.6
    # slope-aware candidates (not in the paper): surfaces at least this steep from the horizontal print
    # without support; their covers are added as alternatives. None: the paper's strict pyramidality only
    slope_deg: float | None = None
    planar_cuts: int = 4  # the best single planar cuts added as alternatives (0: none; see solutions.planar_cuts)
    # not in the paper: 3D, the best pairs of planar cuts (3 sides: a half of one of the two best slope cuts
    # cut again, solutions.cut_pairs) added as alternatives; 0: none. Needs planar_cuts > 0
    cut_pairs: int = 2
    # not in the paper: covers over the atoms of a recursive planar-cut search (bsp.bsp_solutions), under
    # "least support + part_cost_mm3 per part"; 3D. None ("auto"): searched only when no alternative of the
    # paper's stages and the planar cuts is nearly support-free by the proxy (_bsp_worth_it); True: always
    bsp: bool | None = None
    part_cost_mm3: float = 50.0

    def __post_init__(self):
        if self.samples is not None and self.samples < 200:
            raise ValueError(f"samples must be >= 200, got {self.samples}")
        if self.directions is not None and not 2 <= self.directions <= 720:
            raise ValueError(f"directions must be in 2..720, got {self.directions}")
        if self.threshold is not None and not 0.0 < self.threshold <= 1.0:
            raise ValueError(f"threshold must be in (0, 1], got {self.threshold}")
        if not 1 <= self.max_parts <= 64:
            raise ValueError(f"max-parts must be in 1..64, got {self.max_parts}")
        if self.time_limit_s <= 0:
            raise ValueError("time-limit must be > 0")
        if self.slope_deg is not None and not 0.0 < self.slope_deg < 90.0:
            raise ValueError(f"slope must be in (0, 90) degrees from the horizontal, got {self.slope_deg}")
        if not 0 <= self.planar_cuts <= 16:
            raise ValueError(f"planar-cuts must be in 0..16, got {self.planar_cuts}")
        if not 0 <= self.cut_pairs <= 8:
            raise ValueError(f"cut-pairs must be in 0..8, got {self.cut_pairs}")
        if not 0.0 <= self.part_cost_mm3 < 1e9:
            raise ValueError(f"part-cost must be >= 0 mm³, got {self.part_cost_mm3}")
        object.__setattr__(self, "method", Method.parse(self.method, what="method"))
