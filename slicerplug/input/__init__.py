"""Input: files -> a validated, repaired :class:`~slicerplug.input.shape.Shape`.

:mod:`.shape` (``load_shape``: meshes .stl .obj .off .ply .3mf and 2D .geojson .wkt .svg .png .gif .pgm),
:mod:`.meshrepair` (triangle soup -> closed volume), :mod:`.svgread` (SVG regions), :mod:`.silhouette`
(binary images traced into polygons).
"""
