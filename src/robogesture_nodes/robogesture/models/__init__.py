"""Gesture models: the semantic-acoustic aligner, the streaming DiT generator (conditional flow
matching), their losses, checkpoints, streaming inference stages, training loop and benchmarks.

Modules by concept: ``config`` (dataclass configs), ``batch`` (the data contract),
``aligner``, ``dit`` (generator), ``flow`` (path, sampler, guidance), ``losses``, ``model``
(both networks + objectives), ``checkpoint``, ``inference`` (stages), ``train``, ``bench``,
``synthetic`` (a small synthetic task for tests), ``card`` (the model-card template every
MODEL_CARD.md is written from), ``ship`` (copying a trained pair into models/ with its cards).
"""
