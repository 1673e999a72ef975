"""Results: typed :class:`~.model.Result` / :class:`~.model.Alternative` / :class:`~.model.Part`
(:mod:`.model`), built from a pipeline run (:mod:`.summary`, with the 2D part polygons), ordered by the cost
model (:mod:`.ranking`), and written / read as ``summary.json`` + ``labels.npz`` only by :mod:`.files`.
"""
