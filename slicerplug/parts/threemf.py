"""A minimal 3MF writer (core spec) for a plate of several objects, readable by PrusaSlicer and Cura.

Each object's mesh is stored once, placed by its build item's transform. No slicer config is
embedded: PrusaSlicer 2.5 ignores a foreign ``Metadata/Slic3r_PE.config`` on the command line, and
the user's own printer profile should decide the settings. Slice with ``--dont-arrange`` to keep our
layout (PrusaSlicer re-arranges otherwise).
"""
from __future__ import annotations

import io
import zipfile
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

_CONTENT_TYPES = """<?xml version="1.0" encoding="UTF-8"?>
<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">
 <Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>
 <Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>
</Types>
"""
_RELS = """<?xml version="1.0" encoding="UTF-8"?>
<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">
 <Relationship Target="/3D/3dmodel.model" Id="rel0" Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/>
</Relationships>
"""


@dataclass(frozen=True)
class PlateObject:
    """One object on a plate: ``vertices`` (n, 3), ``faces`` (m, 3), ``transform`` (4, 4) to the bed."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    transform: np.ndarray


def plate_3mf_bytes(objects: list[PlateObject]) -> bytes:
    """The bytes of a .3mf file holding ``objects`` as separate build items."""
    if not objects:
        raise ValueError("a plate needs at least one object")
    buf = io.StringIO()
    buf.write('<?xml version="1.0" encoding="UTF-8"?>\n<model unit="millimeter" xml:lang="en-US" '
              'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">\n'
              ' <metadata name="Application">slicerplug</metadata>\n <resources>\n')
    for oid, obj in enumerate(objects, start=1):
        v = np.asarray(obj.vertices, dtype=np.float64).reshape(-1, 3)
        f = np.asarray(obj.faces, dtype=np.int64).reshape(-1, 3)
        if len(f) and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError(f"object {obj.name!r}: face index out of range")
        buf.write(f'  <object id="{oid}" type="model" name={quoteattr(obj.name)}>\n   <mesh>\n    <vertices>\n')
        # One C-level format call for all rows (no per-vertex Python loop).
        buf.write(('     <vertex x="%.6f" y="%.6f" z="%.6f"/>\n' * len(v)) % tuple(v.ravel()))
        buf.write("    </vertices>\n    <triangles>\n")
        buf.write(('     <triangle v1="%d" v2="%d" v3="%d"/>\n' * len(f)) % tuple(f.ravel().tolist()))
        buf.write("    </triangles>\n   </mesh>\n  </object>\n")
    buf.write(" </resources>\n <build>\n")
    for oid, obj in enumerate(objects, start=1):
        t = np.asarray(obj.transform, dtype=np.float64)
        # 3MF uses row vectors: the 12 numbers are the 3x3 (transposed) then the translation.
        m = np.concatenate([t[:3, :3].T.ravel(), t[:3, 3]])
        buf.write(f'  <item objectid="{oid}" transform="{" ".join(f"{x:.9g}" for x in m)}"/>\n')
    buf.write(" </build>\n</model>\n")
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("[Content_Types].xml", _CONTENT_TYPES)
        zf.writestr("_rels/.rels", _RELS)
        zf.writestr("3D/3dmodel.model", buf.getvalue())
    return out.getvalue()

