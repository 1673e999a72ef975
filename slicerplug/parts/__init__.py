"""§4.5 Parts: from a voxel labelling to printable files.

:mod:`.patches` (interface patches and their planes), :mod:`.snapping` (planes onto flat model faces),
:mod:`.cutting` (exact planar cuts with manifold3d, interfaces measured), :mod:`.placement` (base-down
orientation, bed layout), :mod:`.connectors` (alignment pins), :mod:`.threemf` (3MF plate writer),
:mod:`.export` (``export_all``: all of it, STL + 3MF).
"""
