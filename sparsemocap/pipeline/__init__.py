"""Library glue of the live graph that is not model maths.

- :mod:`.stream` — align sites by stamp, resample, low-pass, cut windows (and the offline equivalent);
- :mod:`.stages` — the model's incremental decoder split at the graph's topics (observe, decode, blend);
- :mod:`.sim` — a CMU trial as sensor source and ground truth;
- :mod:`.messages` — conversions between these and the graph's messages;
- :mod:`.realtime` — keeping the nodes on time (precise waits to deadlines, GC settled after start-up);
- :mod:`.training` — train or reuse the artifacts the demo loads;
- :mod:`.cli` — the ``demo`` verb.
"""
