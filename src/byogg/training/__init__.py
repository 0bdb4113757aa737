"""Training of the learned depth models (needs the ``torch`` extra).

Sits above the stages: it may import :mod:`byogg.depth`, :mod:`byogg.io` and :mod:`byogg.eval`.
Nothing here is imported by the core package; the shipped ``tiny`` model runs with onnxruntime only.
"""
