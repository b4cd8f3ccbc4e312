"""The robustness sweep: a controller file over a scenario space, on Dask, classified and reported.

The top layer below the command line: it uses the design's linear
evaluation (``interarea.design``), the co-simulation loop (``interarea.bridge``)
for the fault sweep, and ``interarea.core.cluster`` to run the points.
"""
