"""Proof with real slicers: :mod:`.slicers` finds and runs PrusaSlicer / CuraEngine; :mod:`.compare`
slices the whole model and every part and measures the support saving (``verify_summary``)."""
