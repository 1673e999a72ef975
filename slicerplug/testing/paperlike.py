"""Paper-like test models: the kinds of shape the paper decomposes (its Fig. 1 / 12-15), built here.

Pure functions; each returns a closed, watertight ``trimesh.Trimesh`` of about 80 mm (millimetres,
z up, resting on z = 0), built with manifold3d through the package's one adapter. Every one of them
needs support when printed whole in any orientation; :data:`ANALYTIC` gives each one's volume
from its dimensions (exact for the prisms, the primitives' true volumes where they are polygonal
approximations) for tests.

- :func:`figure_with_arms`: legs, a torso, two arms held out sideways (a T-pose), a round head
- :func:`table_with_legs`: a top on four round legs standing on disc feet
- :func:`helix`: a circle swept twice around the vertical axis (a twisted extrusion)
- :func:`genus3`: three fused tori in a row, lying flat
- :func:`lamp`: a dome shade open downward over a thin stem on a disc base
- :func:`h_extruded`: an H (two posts and a crossbar), the crossbar thinner than the posts and
  centred in depth, so it floats when the H lies flat and bridges when it stands

``MODELS`` maps a name to its builder (the benchmark ``benchmarks/real_slicer_decides.py`` uses it).
"""
from __future__ import annotations

import math

import trimesh

from ..geometry.manifold import CrossSection, Manifold, arrays, union

__all__ = ["ANALYTIC", "MODELS", "figure_with_arms", "genus3", "h_extruded", "helix", "lamp", "table_with_legs"]

SEGMENTS = 64  # circular segments of round primitives


def _mesh(man: Manifold, what: str) -> trimesh.Trimesh:
    if man.is_empty() or man.volume() <= 0:
        raise RuntimeError(f"{what}: manifold3d returned an empty solid")
    v, f = arrays(man)
    mesh = trimesh.Trimesh(v, f, process=True)
    mesh.apply_translation([0.0, 0.0, -mesh.bounds[0][2]])  # resting on z = 0
    if not mesh.is_watertight or mesh.volume <= 0:
        raise RuntimeError(f"{what}: not a closed solid")
    return mesh


def _box(size, centre) -> Manifold:
    return Manifold.cube(tuple(float(s) for s in size), center=True).translate(tuple(float(c) for c in centre))


def _cyl_z(r: float, h: float, z0: float = 0.0, xy=(0.0, 0.0)) -> Manifold:
    return Manifold.cylinder(float(h), float(r), float(r), SEGMENTS).translate((float(xy[0]), float(xy[1]), float(z0)))


def _poly_area(r: float, n: int = SEGMENTS) -> float:
    """Area of the regular n-gon inscribed in a circle of radius r (manifold3d's circle)."""
    return 0.5 * n * r * r * math.sin(2 * math.pi / n)


# ----------------------------------------------------------------------------- the models

def figure_with_arms(*, height: float = 80.0) -> trimesh.Trimesh:
    """A standing figure in a T-pose: two legs, a torso, arms held straight out sideways, a head.

    The arms (round, centred in the torso's depth) overhang when the figure stands, float above
    the bed when it lies on its back or front, and the head is a sphere: support in every pose.
    """
    s = height / 80.0
    legs = [_box((9 * s, 12 * s, 30 * s), (x * s, 0, 15 * s)) for x in (-7, 7)]
    torso = _box((26 * s, 18 * s, 32 * s), (0, 0, 46 * s))
    arms = Manifold.cylinder(80 * s, 5 * s, 5 * s, SEGMENTS, center=True).rotate((0.0, 90.0, 0.0)).translate(
        (0.0, 0.0, 56 * s))
    neck = _cyl_z(4 * s, 4 * s, 61 * s)
    head = Manifold.sphere(9 * s, SEGMENTS).translate((0.0, 0.0, 71 * s))
    return _mesh(union([*legs, torso, arms, neck, head], step="figure"), "figure_with_arms")


def table_with_legs(*, length: float = 80.0) -> trimesh.Trimesh:
    """A table: a top 80 x 50 x 6 mm on four round legs (r 3 mm) standing on disc feet (r 7 mm, 4 mm).

    Upright the top overhangs; upside down the feet overhang the legs' ends; on a side the legs stick
    out: support in every orientation.
    """
    s = length / 80.0
    top = _box((80 * s, 50 * s, 6 * s), (0, 0, 47 * s))
    legs, feet = [], []
    for x in (-33, 33):
        for y in (-18, 18):
            legs.append(_cyl_z(3 * s, 40.5 * s, 3.9 * s, (x * s, y * s)))  # into the foot and the top by 0.1 / 0.4
            feet.append(_cyl_z(7 * s, 4 * s, 0.0, (x * s, y * s)))
    return _mesh(union([top, *legs, *feet], step="table"), "table_with_legs")


def helix(*, turns: float = 2.0, radius: float = 30.0, tube: float = 6.0, height: float = 80.0) -> trimesh.Trimesh:
    """A circle of radius ``tube`` at distance ``radius`` from the z axis, swept ``turns`` times around it
    while rising ``height`` (manifold3d's twisted extrusion: every horizontal section is that circle).

    The coil's underside is nearly flat (rise per turn 40 mm over a 188 mm circumference): support
    standing or lying.
    """
    circle = CrossSection.circle(float(tube), SEGMENTS).translate((float(radius), 0.0))
    steps = max(16, int(round(96 * turns)))
    man = Manifold.extrude(circle, float(height), steps, float(360.0 * turns))
    return _mesh(man, "helix")


def genus3(*, major: float = 12.0, tube: float = 5.0, spacing: float = 22.0) -> trimesh.Trimesh:
    """Three tori (major radius 12, tube 5 mm) in a row along x, 22 mm apart, each fused with the next:
    genus 3, 78 mm long, lying flat (their round undersides need support; so does any other pose)."""
    ring = CrossSection.circle(float(tube), 32).translate((float(major), 0.0))
    torus = Manifold.revolve(ring, SEGMENTS)  # around z, lying flat
    tori = [torus.translate((float(k * spacing), 0.0, 0.0)) for k in (-1, 0, 1)]
    return _mesh(union(tori, step="genus3"), "genus3")


def lamp(*, height: float = 80.0) -> trimesh.Trimesh:
    """A table lamp: a disc base (r 22, 4 mm), a thin stem (r 3 mm) and a hemispherical shade
    (outer r 30, wall 2.5 mm) open downward, its top at ``height``. Upright the shade's inside and rim
    overhang; upside down the base sits on the thin stem and the dome's rim is horizontal."""
    s = height / 80.0
    base = _cyl_z(22 * s, 4 * s)
    stem = _cyl_z(3 * s, 75 * s, 3.9 * s)  # from inside the base to inside the dome's wall
    r_out, r_in, zc = 30 * s, 27.5 * s, 50 * s
    shell = Manifold.sphere(r_out, SEGMENTS) - Manifold.sphere(r_in, SEGMENTS)
    below = _box((3 * r_out, 3 * r_out, 2 * r_out), (0, 0, -r_out))  # cut the lower half away
    shade = (shell - below).translate((0.0, 0.0, zc))
    return _mesh(union([base, stem, shade], step="lamp"), "lamp")


def h_extruded(*, height: float = 80.0, depth: float = 20.0, bar_depth: float = 10.0) -> trimesh.Trimesh:
    """An H: two posts 14 x ``depth`` x 80 mm, 66 mm apart outside to outside, and a 14 mm crossbar at
    mid height, ``bar_depth`` deep and centred in depth (``bar_depth == depth``: the plain extruded H,
    which prints flat without support). With the thinner bar the H needs support lying flat (the bar
    floats) and standing (the bar's underside bridges the posts)."""
    s = height / 80.0
    posts = [_box((14 * s, depth, 80 * s), (x * s, 0, 40 * s)) for x in (-26, 26)]
    bar = _box((38.2 * s, bar_depth, 14 * s), (0, 0, 40 * s))  # into both posts by 0.1
    return _mesh(union([*posts, bar], step="H"), "h_extruded")


MODELS = {"figure_with_arms": figure_with_arms, "table_with_legs": table_with_legs, "helix": helix,
          "genus3": genus3, "lamp": lamp, "h_extruded": h_extruded}


def _analytic() -> dict:
    """Volumes from the default dimensions (mm³): the polygonal primitives' own volumes where exact,
    else the smooth solid's; overlaps of fused pieces subtracted where they are simple."""
    pa = _poly_area
    leg = 9 * 12 * 30
    arm_out = pa(5) * (80 - 26)  # the arms outside the torso
    fig = 2 * leg + 26 * 18 * 32 + arm_out + pa(4) * 1 + 4 / 3 * math.pi * 9 ** 3  # neck: ~1 mm shows; head: smooth sphere
    table = 80 * 50 * 6 + 4 * pa(3) * 40 + 4 * pa(7) * 4  # the legs between the feet (4 mm) and the top (44 mm)
    hel = pa(6) * 80
    g3 = 3 * 2 * math.pi ** 2 * 12 * 5 ** 2  # minus the two lens-shaped overlaps (see the test's tolerance)
    shade = 2 / 3 * math.pi * (30 ** 3 - 27.5 ** 3)
    lmp = pa(22) * 4 + pa(3) * (80 - 2.5 - 4) + shade  # stem from the base's top to the dome's inner wall
    h = 2 * 14 * 20 * 80 + 38 * 10 * 14
    return {"figure_with_arms": fig, "table_with_legs": table, "helix": hel, "genus3": g3, "lamp": lmp,
            "h_extruded": h}


ANALYTIC = _analytic()
