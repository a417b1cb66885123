"""Feature baselines for the social scene understanding queries: ALL and FAV over text encoders.

The paper's CLIP_ALL compares the query's CLIP feature with every node's and returns the best
match; CLIP_FAV does the same over the people only. A run's graph holds no image features,
so each node is described in words and a text encoder embeds both sides: the class, and for
a person each of its activity edges as "<frame> <phrase> <target class>". Both baselines
return the top-k nodes, k = the number of answers the query asks for (one or two).

Encoders sit in a table behind one interface (`TEXT_ENCODERS`):

- `tfidf`: scikit-learn's `TfidfVectorizer` fitted on the graph's node descriptions, words
  lemmatised (lemminflect), English stop words dropped; needs nothing more.
- `open_clip`: an open_clip model's text tower loaded from a local checkpoint
  (`create_model(name, pretrained=path)`); needs open_clip_torch and the file, fetches nothing.
"""

from __future__ import annotations

import re
from abc import ABC, abstractmethod
from collections.abc import Sequence
from functools import cache
from pathlib import Path
from typing import Literal

import numpy as np

from pipeline.registry import load_backend
from s3dsg.errors import InputError
from s3dsg.graph import SocialSceneGraph

Scope = Literal["all", "fav"]
TEXT_ENCODERS: dict[str, str] = {
    "tfidf": "pipeline.evaluation.baselines:TfidfEncoder",
    "open_clip": "pipeline.evaluation.baselines:OpenClipEncoder",
}
DEFAULT_CLIP = "ViT-B-32"


class TextEncoder(ABC):
    """Texts to L2-normalised feature rows; `fit` sees the node descriptions first."""

    name: str = ""

    def fit(self, documents: Sequence[str]) -> None:  # noqa: B027 - optional: most encoders are fixed
        """Adapt to the documents (a vocabulary); the default does nothing."""

    @abstractmethod
    def encode(self, texts: Sequence[str]) -> np.ndarray: ...


def make_encoder(name: str, checkpoint: str | Path | None = None, model: str | None = None) -> TextEncoder:
    return load_backend(TEXT_ENCODERS, name, "text encoder")(checkpoint=checkpoint, model=model)


@cache
def _lemma(word: str) -> str:
    from lemminflect import getAllLemmas

    lemmas = getAllLemmas(word)
    for pos in ("VERB", "NOUN", "ADJ"):
        if pos in lemmas:
            return lemmas[pos][0].lower()
    return word


def _analyse(text: str) -> list[str]:
    from sklearn.feature_extraction.text import ENGLISH_STOP_WORDS

    words = re.findall(r"[a-z][a-z]+", text.lower().replace("_", " "))
    return [_lemma(w) for w in words if w not in ENGLISH_STOP_WORDS]


class TfidfEncoder(TextEncoder):
    name = "tfidf"

    def __init__(self, checkpoint: str | Path | None = None, model: str | None = None) -> None:
        if checkpoint is not None or model is not None:
            raise InputError("the tfidf encoder takes no --checkpoint or --clip-model")
        self._vectorizer = None

    def fit(self, documents: Sequence[str]) -> None:
        from sklearn.feature_extraction.text import TfidfVectorizer

        self._vectorizer = TfidfVectorizer(analyzer=_analyse, sublinear_tf=True)
        try:
            self._vectorizer.fit(list(documents))
        except ValueError:  # no word at all in any description: every similarity is 0
            self._vectorizer = None

    def encode(self, texts: Sequence[str]) -> np.ndarray:
        if self._vectorizer is None:
            return np.zeros((len(texts), 1))
        return self._vectorizer.transform(list(texts)).toarray()  # rows are L2-normalised already


class OpenClipEncoder(TextEncoder):
    """An open_clip text tower from a local checkpoint (nothing is fetched from a hub)."""

    name = "open_clip"

    def __init__(self, checkpoint: str | Path | None = None, model: str | None = None) -> None:
        if checkpoint is None:
            raise InputError("the open_clip encoder needs --checkpoint PATH (a local weights file)")
        path = Path(checkpoint)
        if not path.is_file():
            raise InputError(f"{path}: no such checkpoint file")
        try:
            import open_clip
        except ImportError as exc:
            raise InputError(f"the open_clip encoder needs open_clip_torch installed ({exc})") from None
        import torch

        self.model_name = model or DEFAULT_CLIP
        if self.model_name not in open_clip.list_models():
            raise InputError(f"unknown open_clip model {self.model_name!r}; see open_clip.list_models()")
        try:
            self._model = open_clip.create_model(self.model_name, pretrained=str(path))
        except (AssertionError, RuntimeError, KeyError, ValueError) as exc:  # another architecture's weights
            raise InputError(f"{path}: not an open_clip {self.model_name} checkpoint: {exc}") from None
        self._model.eval()
        self._tokenizer = open_clip.get_tokenizer(self.model_name)
        self._torch = torch

    def encode(self, texts: Sequence[str]) -> np.ndarray:
        with self._torch.no_grad():
            features = self._model.encode_text(self._tokenizer(list(texts)))
            features = features / features.norm(dim=-1, keepdim=True).clamp_min(1e-12)
        return features.cpu().numpy().astype(np.float64)


def node_descriptions(graph: SocialSceneGraph) -> dict[str, str]:
    """Each node in words: its class; a person adds '<frame> <phrase> <target class>' per edge."""
    out = {}
    classes = {n.id: n.class_name.replace("_", " ") for n in graph.nodes()}
    for node in graph.nodes():
        words = [classes[node.id]]
        if node.kind == "human":
            for edge in graph.edges_of(node.id):
                words.append(
                    " ".join(w for w in (edge.frame.lower(), edge.phrase, classes[edge.object]) if w)
                )
        out[node.id] = "; ".join(words)
    return out


class FeatureBaseline:
    """ALL (`scope="all"`: every node) or FAV (`"fav"`: people only), ranked by cosine similarity."""

    def __init__(self, graph: SocialSceneGraph, encoder: TextEncoder, scope: Scope = "all") -> None:
        self.scope = scope
        self.descriptions = node_descriptions(graph)
        encoder.fit(list(self.descriptions.values()))
        self.encoder = encoder
        ids = list(self.descriptions)
        humans = {h.id for h in graph.humans}
        self.ids = [i for i in ids if scope == "all" or i in humans]
        feats = encoder.encode([self.descriptions[i] for i in self.ids]) if self.ids else np.zeros((0, 1))
        self.features = feats

    def scores(self, query: str) -> dict[str, float]:
        if not self.ids:
            return {}
        q = self.encoder.encode([query])[0]
        return dict(zip(self.ids, (self.features @ q).tolist(), strict=True))

    def rank(self, query: str, k: int) -> list[str]:
        """The k best nodes, best first; ties keep the graph's node order."""
        scores = self.scores(query)
        order = sorted(range(len(self.ids)), key=lambda i: (-scores[self.ids[i]], i))
        return [self.ids[i] for i in order[:k]]
