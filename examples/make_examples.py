"""Regenerate the bundled examples with slicerplug's own generators:

    python examples/make_examples.py

- ``mushroom.stl``: a 40 mm mushroom (stem 12 mm wide, 18 mm tall; a domed cap 40 mm across)
  standing on z = 0. Cutting at the cap's underside (z = 18) gives two support-free parts.
- ``house.geojson``: a 2D house with eaves, a chimney and a door, 60 mm wide (a Feature).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import shapely
import shapely.affinity

from slicerplug.fileio import atomic_write_bytes, atomic_write_text
from slicerplug.testing.synthetic import generate, mushroom_mesh

HERE = Path(__file__).resolve().parent


def main() -> None:
    mesh = mushroom_mesh(stem_radius_mm=6.0, stem_height_mm=18.0, cap_radius_mm=20.0, cap_height_mm=12.0,
                         cap_rim_mm=3.0, segments=64)
    atomic_write_bytes(HERE / "mushroom.stl", mesh.export(file_type="stl"))
    # seed 3 draws a house with a chimney and a door; canonical frame (upright), 60 mm wide
    house, truth = generate("house", 3, dimension=2, size_mm=60.0, rotate=False)
    house = shapely.set_precision(house, 1e-3)
    x0, y0 = house.bounds[:2]
    house = shapely.affinity.translate(house, -x0, -y0)
    feature = {"type": "Feature",
               "properties": {"name": "house with eaves", "units": "mm",
                              "cut_y_mm": round(float(truth.cut_point[1] - y0), 3)},
               "geometry": shapely.geometry.mapping(house)}
    atomic_write_text(HERE / "house.geojson", json.dumps(feature, indent=1) + "\n")
    print(f"mushroom.stl: {len(mesh.faces)} triangles, volume {mesh.volume:.0f} mm3, "
          f"extents {np.round(mesh.extents, 1).tolist()} mm")
    print(f"house.geojson: area {house.area:.0f} mm2, bounds {np.round(house.bounds, 1).tolist()}, "
          f"{len(house.interiors)} holes")


if __name__ == "__main__":
    main()
