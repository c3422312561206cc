"""Evaluation: the paper's metrics, the modality-eclipse diagnostics and the harness behind
``robogesture eval`` (docs/EVAL.md).

- :mod:`.motion_metrics`   FGD (Frechet distance), BC (paper form + EMAGE variant), motion beats,
                           DIV, MSE, Col (via :mod:`robogesture.safety.metrics`)
- :mod:`.semantic_metrics` top-1 / top-5 / macro-F1, semantic-equivalent credit, keyword hit rate
- :mod:`.eclipse`          audio/history swap MSE, audio-shuffle FGD, gradient ratio
- :mod:`.motion_encoder`   the FGD feature extractor (temporal conv autoencoder) + training
- :mod:`.motion_classifier` the gesture classifier that judges the hit rate + training
- :mod:`.harness`          ``evaluate(...)`` -> the report dict; :mod:`.report` JSON / markdown / PNG
- :mod:`.backend`          the shipped model through the models package's streaming stages

Submodules are imported on use (torch is only needed by the models and the backend).
"""
