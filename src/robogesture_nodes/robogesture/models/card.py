"""Model cards: the one template every ``MODEL_CARD.md`` in the project is written from.

    write_model_card(directory, "rvq_mel audio tokenizer", [("Interface", text), ...], intro=paragraph)

A card is a title, optional introduction paragraphs and (heading, text) sections, in markdown::

    # <title>

    <intro paragraph>

    ## <heading>
    <text>

Writers: the shipped gesture models (:mod:`robogesture.models.ship`), the audio tokenizers
(:mod:`robogesture.audio.tokenizer_training`), the FGD encoder and the motion classifier
(``robogesture eval --train-fgd-encoder / --train-classifier``). Each card states what the model
is, what it was trained on, how it did and the commands that reproduce it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

CARD_FILE = "MODEL_CARD.md"


def card_text(title: str, sections: Sequence[tuple[str, str]], intro: Sequence[str] = ()) -> str:
    """The markdown of a card (see the module docstring)."""
    body = [f"# {title}", ""]
    for paragraph in intro:
        body += [paragraph, ""]
    for head, text in sections:
        body += [f"## {head}", text, ""]
    return "\n".join(body)


def write_model_card(
    directory: str | Path, title: str, sections: Sequence[tuple[str, str]], intro: Sequence[str] = ()
) -> Path:
    """Write ``MODEL_CARD.md`` into ``directory`` (created if needed); returns its path."""
    path = Path(directory) / CARD_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(card_text(title, sections, intro))
    return path
