"""Training the project's audio tokenizers (``robogesture train-tokenizer``).

- :mod:`.corpus`: the training clips, speech synthesised from the corpora's sentence generator
  (:func:`robogesture.data.scripts.make_sentences`) or a folder of audio files;
- :mod:`.kmeans`: residual k-means, the quantiser training both tokenizers share;
- :mod:`.rvq_mel`: the ``rvq_mel`` tokenizer (codebooks over causal log-mel frames);
- :mod:`.whisper_rvq`: the semantic codebooks of the ``whisper_rvq`` tokenizer (whisper-base
  encoder states).

Each trainer saves the tokenizer (robogesture/audio/tokenizer/) and its MODEL_CARD.md
(:func:`robogesture.models.card.write_model_card`).
"""
