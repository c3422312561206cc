"""The semi-synthetic audio-motion data pipeline and the corpus training adapter. See docs/DATA.md.

Making corpora: ``scripts`` (the one sentence generator), ``tagging``, ``splits``, ``beat``,
``blending``, ``safety``, ``pipeline`` (one sample end to end), ``synth`` (a corpus in parallel),
``corpus`` (the on-disk format), ``eval_corpus``. Training on them: ``training`` (the adapter
config/train_stage*.yaml names) over ``training_options``, ``corpus_checks``, ``target_cache``
(codes + ``beat_target`` per utterance), ``windows`` and ``normalization``.
"""
