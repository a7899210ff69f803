"""The semantic parser: English instruction -> postfix LTL (Patel, Pavlick, Tellex, RSS 2020, §IV).

Encoder: word embeddings and a bidirectional LSTM (state 30 per direction) over the normalised
instruction, in which every landmark mention found by `text.LandmarkMatcher` is one placeholder
word carrying two flags (a mention; an inexact one).

Decoder: feed-forward, not recurrent. At each step it embeds the last K=4 output tokens (size 12),
the current stack depth of the postfix prefix and the encoder state of the mention it copied last,
attends over the encoder states, and scores every output token through a hidden layer (50).
Propositions get a pointer term besides: the attention score of the mentions of that landmark
(log-sum-exp over its mentions, plus a learned bonus for mentions already emitted), so a name
learnt in one instruction is read in any other; a landmark never mentioned gets one learned score.
Because the decoder sees only a window, all steps of a known sequence are scored in parallel.

Decoding is type-constrained (`ltl.allowed_kinds`, `ltl.DEPTH_CHANGE`): a token is allowed only when
the prefix can still be completed into one formula within the budget, and <eos> only when the
prefix is one formula. Every output is therefore well formed. The grammar also leaves out every
binary operator that would make a node saying no more than one of its operands (`ltl.redundant`
on the prefix's operand stack: a & b where b entails a, a | a, a & !a ...). The decoder sees only
its last few tokens, so without that rule it happily repeats a pattern it has just written
(`F a & F (F a & !b)`, and again around that, up to the token budget), each repetition costing
almost nothing; such chains filled the top of the beam. Unlike the type constraint the rule
prunes after the softmax, without renormalising: a beam's score stays the network's sequence
log-probability, and the mass the network gave a redundant spelling goes to no other reading
(renormalised, it went to whatever sibling token the city model liked next: "go to X but never
fly over Y" became "end at X"). Beam search keeps the 20 best; `parse` merges the spellings of
one meaning (`merge_equivalent`).
"""
from __future__ import annotations

import copy
import json
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np
import torch
from safetensors.torch import save_file
from threadpoolctl import threadpool_limits
from torch import nn

from ltl_planner_node import ltl
from ltl_parser_node.text import LANDMARK_TOKEN, TEXT_FORMS, EncodedText, LandmarkMatcher, \
    encode_text
from ltl_parser_node.weights import ModelFileError, checked_sizes, load_network, read_model_json

PAD, UNK = "<pad>", "<unk>"
EOS = "<eos>"
OPERATOR_TOKENS = ("!", "F", "G", "&", "|", "U")
"""Default output operators: all of ltl.OPERATORS but X. The reward trace has one state per
landmark while a flown path has one per cell, so "next" means different things in training and
in flight; X only lets the parser fit trajectories spuriously ("at_goal X X X F")."""
GENERAL_OPERATORS = ("!", "X", "F", "G", "&", "|", "U")
"""The general parser's operators: all of ltl.OPERATORS. Its training rewards parses on
pattern trajectories whose states are landmark visits, where "next" (prompt reactions, bound
delays) is meant and measured; the paper's city rows never reward an X the planner's cell paths
would read differently."""
MODEL_FILE, CONFIG_FILE, VOCAB_FILE = "model.safetensors", "config.json", "vocab.json"
SLOT_FORMAT = "<lm{}>"
"""Output token of the general parser's k-th landmark slot (1-based): the k-th distinct
landmark the instruction names, grounded to the environment's proposition at decode time."""


@dataclass(frozen=True)
class Candidate:
    """One parse: a postfix formula and its log-probability under the model."""

    postfix: str
    score: float


@dataclass
class ModelConfig:
    """Sizes; the defaults are the paper's (encoder state 30, decoder hidden 50, K=4, size 12)."""

    word_dim: int = 50
    encoder_state: int = 30
    decoder_hidden: int = 50
    token_dim: int = 12
    history: int = 4
    depth_dim: int = 8
    remaining_dim: int = 4
    max_remaining: int = 4
    max_depth: int = 12
    max_tokens: int = 24
    dropout: float = 0.1

    @classmethod
    def from_json(cls, values: dict, what: str) -> "ModelConfig":
        """config.json's "model", every size checked against MODEL_LIMITS (ModelFileError)."""
        if not isinstance(values, dict):
            raise ModelFileError(f"{what}: \"model\" must be an object")
        return cls(**checked_sizes({"remaining_dim": 0, **values}, MODEL_LIMITS, what))


MODEL_LIMITS: dict[str, tuple[type, float, float]] = {
    **{name: (int, 1, 4096) for name in ("word_dim", "encoder_state", "decoder_hidden",
                                         "token_dim", "depth_dim")},
    "remaining_dim": (int, 0, 4096), "history": (int, 1, 64), "max_remaining": (int, 0, 64),
    "max_depth": (int, 1, 256), "max_tokens": (int, 1, 400), "dropout": (float, 0.0, 1.0)}
"""What a saved ModelConfig may hold: (type, low, high). Beyond these a file is not a parser we
made, and its sizes would only cost memory (max_tokens: the planner's largest formula)."""


GENERAL_CONFIG = ModelConfig(word_dim=64, encoder_state=64, decoder_hidden=128, token_dim=16,
                             history=6, depth_dim=12, remaining_dim=6, max_remaining=6,
                             max_depth=24, max_tokens=64, dropout=0.1)
"""The general parser's sizes: larger than the paper's, to read every pattern family (a
strictly ordered visit of five landmarks is 62 tokens) over any map's names."""


@dataclass
class Vocabulary:
    """Input words, output tokens (<eos>, operators, then the environment's propositions, or
    for a general parser `slots` landmark slots) and the landmark names the matcher reads
    ({proposition: [name, alias, ...]}; none for a general parser, which is given the
    environment's names when it parses). ``text_form`` names how the words between mentions
    are read (`text.TEXT_FORMS`)."""

    words: list[str]
    landmarks: dict[str, list[str]]
    operators: tuple[str, ...] = OPERATOR_TOKENS
    slots: int = 0
    text_form: str = "avoid"
    outputs: list[str] = field(init=False)

    def __post_init__(self) -> None:
        unknown = set(self.operators) - set(ltl.OPERATORS)
        if unknown:
            raise ValueError(f"unknown operator(s) {sorted(unknown)}")
        if self.slots and self.landmarks:
            raise ValueError("a general vocabulary has slots, not an environment's landmarks")
        if self.text_form not in TEXT_FORMS:
            raise ValueError(f"unknown text form {self.text_form!r}")
        landmark_outputs = ([SLOT_FORMAT.format(k + 1) for k in range(self.slots)]
                            if self.slots else list(self.landmarks))
        self.outputs = [EOS, *self.operators, *landmark_outputs]
        self.word_index = {w: i for i, w in enumerate(self.words)}
        self.output_index = {t: i for i, t in enumerate(self.outputs)}
        self.first_proposition = 1 + len(self.operators)
        self.matcher = LandmarkMatcher(self.landmarks)

    @classmethod
    def build(cls, utterances: Iterable[str], landmarks: Mapping[str, Sequence[str]],
              min_count: int = 1) -> "Vocabulary":
        """Words seen at least min_count times (after mentions became placeholders)."""
        matcher = LandmarkMatcher(landmarks)
        counts: dict[str, int] = {}
        for text in utterances:
            for w in encode_text(text, matcher).tokens:
                counts[w] = counts.get(w, 0) + 1
        kept = sorted(w for w, c in counts.items() if c >= min_count and w != LANDMARK_TOKEN)
        return cls([PAD, UNK, LANDMARK_TOKEN, *kept], {p: list(v) for p, v in landmarks.items()})

    @classmethod
    def general(cls, encoded: Iterable[EncodedText], slots: int, min_count: int = 2,
                operators: tuple[str, ...] = GENERAL_OPERATORS) -> "Vocabulary":
        """A general parser's vocabulary: the words of instructions already encoded with
        their own maps' matchers, kept when seen min_count times."""
        counts: dict[str, int] = {}
        for enc in encoded:
            for w in enc.tokens:
                counts[w] = counts.get(w, 0) + 1
        kept = sorted(w for w, c in counts.items() if c >= min_count and w != LANDMARK_TOKEN)
        return cls([PAD, UNK, LANDMARK_TOKEN, *kept], {}, operators, slots, "canonical")

    @property
    def is_general(self) -> bool:
        return self.slots > 0
    @property
    def propositions(self) -> list[str]:
        return self.outputs[self.first_proposition:]

    def to_json(self) -> dict:
        return {"words": self.words, "landmarks": self.landmarks,
                "operators": list(self.operators), "slots": self.slots,
                "text_form": self.text_form, "outputs": self.outputs}

    @classmethod
    def from_json(cls, payload: dict) -> "Vocabulary":
        """The vocabulary of vocab.json, its types checked (ValueError)."""
        def strings(value: object) -> bool:
            return isinstance(value, list) and all(isinstance(v, str) for v in value)

        if not (isinstance(payload, dict) and strings(payload.get("words"))
                and isinstance(payload.get("landmarks"), dict)
                and all(strings(v) for v in payload["landmarks"].values())
                and strings(payload.get("operators", []))):
            raise ValueError("vocab.json must hold \"words\" (a list of text), \"landmarks\" "
                             "({proposition: [name, ...]}) and optionally \"operators\"")
        vocab = cls(list(payload["words"]), {p: list(v) for p, v in payload["landmarks"].items()},
                    tuple(payload.get("operators", OPERATOR_TOKENS)),
                    int(payload.get("slots", 0)), str(payload.get("text_form", "avoid")))
        if payload.get("outputs", vocab.outputs) != vocab.outputs:
            raise ValueError("vocab.json: output tokens do not match its landmarks")
        return vocab


@dataclass
class EncodedInput:
    """An instruction ready for the network: word ids, mention flags, and which landmark each
    position mentions (a proposition x position 0/1 matrix)."""

    text: EncodedText
    word_ids: torch.Tensor  # (T,)
    flags: torch.Tensor  # (T, 2)
    mentions: torch.Tensor  # (P, T) float
    positions: dict[int, list[int]]  # output id of a proposition -> its mention positions
    grounding: dict[int, str]  # output id of a landmark token -> its proposition
    output_mask: np.ndarray  # (V,) bool: landmark slots past the mentioned ones are off


@dataclass
class DecoderState:
    """What the decoder knows about a prefix: its tokens, stack depth, the position of the
    mention copied last (T for none) and the propositions emitted so far (from which it also
    sees how many mentioned landmarks are still to be emitted) and its operand stack."""

    tokens: tuple[int, ...] = ()
    depth: int = 0
    copy_position: int = -1
    emitted: frozenset[int] = frozenset()
    stack: tuple[ltl.Formula, ...] = ()  # the subformulas of the prefix (`ltl.stack_after`)


class Seq2Seq(nn.Module):
    """BiLSTM encoder + windowed feed-forward decoder with attention and a landmark pointer."""

    def __init__(self, config: ModelConfig, n_words: int, n_outputs: int, n_propositions: int):
        super().__init__()
        c = config
        self.config = c
        self.n_outputs = n_outputs
        self.n_propositions = n_propositions
        state = 2 * c.encoder_state
        self.word_embedding = nn.Embedding(n_words, c.word_dim, padding_idx=0)
        self.encoder = nn.LSTM(c.word_dim + 2, c.encoder_state, batch_first=True,
                               bidirectional=True)
        self.token_embedding = nn.Embedding(n_outputs + 1, c.token_dim)  # last row: BOS
        self.depth_embedding = nn.Embedding(c.max_depth + 1, c.depth_dim)
        self.remaining_embedding = nn.Embedding(c.max_remaining + 1, c.remaining_dim)
        control = c.history * c.token_dim + c.depth_dim + c.remaining_dim + state
        self.attention_query = nn.Linear(control, state)
        self.hidden = nn.Linear(control + state, c.decoder_hidden)
        self.output = nn.Linear(c.decoder_hidden, n_outputs)
        self.pointer_query = nn.Linear(c.decoder_hidden, state)
        self.emitted_bonus = nn.Parameter(torch.zeros(()))
        self.unmentioned_score = nn.Parameter(torch.full((), -3.0))
        self.dropout = nn.Dropout(c.dropout)

    def encode(self, word_ids: torch.Tensor, flags: torch.Tensor) -> torch.Tensor:
        """(T,) word ids and (T, 2) flags -> (T+1, 2*state) encoder states, plus a zero row
        that stands for 'no mention copied yet'."""
        x = torch.cat([self.dropout(self.word_embedding(word_ids)), flags], dim=-1)
        states, _ = self.encoder(x.unsqueeze(0))
        states = self.dropout(states[0])
        return torch.cat([states, states.new_zeros(1, states.shape[1])], dim=0)

    def log_probs(self, states: torch.Tensor, mentions: torch.Tensor, history: torch.Tensor,
                  depth: torch.Tensor, copy_position: torch.Tensor, emitted: torch.Tensor,
                  allowed: torch.Tensor) -> torch.Tensor:
        """Next-token log-probabilities for any batch shape S of decoder steps.

        states (T+1, D) from `encode`; mentions (P, T); history S+(K,) token ids; depth S;
        copy_position S (T = none); emitted S+(P,) 0/1 of propositions already output;
        allowed S+(V,) bool. Returns S+(V,) with -inf on disallowed tokens.
        """
        encoder_states = states[:-1]
        mentioned = (mentions.sum(-1) > 0).float()
        remaining = ((1.0 - emitted) @ mentioned).long().clamp(max=self.config.max_remaining)
        control = torch.cat([self.token_embedding(history).flatten(-2),
                             self.depth_embedding(depth.clamp(max=self.config.max_depth)),
                             self.remaining_embedding(remaining),
                             states[copy_position]], dim=-1)
        attention = torch.softmax(self.attention_query(control) @ encoder_states.T, dim=-1)
        context = attention @ encoder_states
        hidden = self.dropout(torch.tanh(self.hidden(torch.cat([control, context], dim=-1))))
        logits = self.output(hidden)
        emitted_positions = (emitted @ mentions).clamp(max=1.0)  # S+(T,)
        pointer = (self.pointer_query(hidden) @ encoder_states.T
                   + self.emitted_bonus * emitted_positions)
        masked = pointer.unsqueeze(-2) + (mentions - 1.0) * 1e4  # S+(P, T); only real mentions
        copy = torch.logsumexp(masked, dim=-1)
        copy = torch.where(mentions.sum(-1) > 0, copy, self.unmentioned_score.expand_as(copy))
        first = self.n_outputs - self.n_propositions
        logits = torch.cat([logits[..., :first], logits[..., first:] + copy], dim=-1)
        logits = logits.masked_fill(~allowed, float("-inf"))
        return torch.log_softmax(logits, dim=-1)


class StepScorer:
    """`Seq2Seq.log_probs` for one instruction in NumPy, for fast beam search.

    Every linear layer that reads the decoder's control vector is split by input block, so the
    embeddings of the history tokens, the depth and the copied encoder state become lookup
    tables computed once per instruction; a decoder step is then a handful of small gathers and
    matrix products (about 20x faster than the same maths as torch calls on tiny tensors).
    """

    def __init__(self, net: Seq2Seq, states: torch.Tensor, mentions: torch.Tensor):
        c = net.config
        f = lambda t: t.detach().numpy().astype(np.float64)
        h_ext = f(states)  # (T+1, D), last row zeros
        enc = h_ext[:-1]
        k, td, dd, rd = c.history, c.token_dim, c.depth_dim, c.remaining_dim
        tok, dep = f(net.token_embedding.weight), f(net.depth_embedding.weight)
        wq, wh = f(net.attention_query.weight), f(net.hidden.weight)
        blocks = [slice(i * td, (i + 1) * td) for i in range(k)]
        dep_cols = slice(k * td, k * td + dd)
        rem_cols = slice(k * td + dd, k * td + dd + rd)
        copy_cols = slice(k * td + dd + rd, wq.shape[1])
        rem = f(net.remaining_embedding.weight)
        self.q_remaining, self.h_remaining = rem @ wq[:, rem_cols].T, rem @ wh[:, rem_cols].T
        self.max_remaining = c.max_remaining
        self.q_tokens = [tok @ wq[:, b].T for b in blocks]
        self.q_depth = dep @ wq[:, dep_cols].T
        self.q_copy = h_ext @ wq[:, copy_cols].T + f(net.attention_query.bias)
        self.h_tokens = [tok @ wh[:, b].T for b in blocks]
        self.h_depth = dep @ wh[:, dep_cols].T
        self.h_copy = h_ext @ wh[:, copy_cols].T + f(net.hidden.bias)
        self.h_context = enc @ wh[:, wq.shape[1]:].T  # (T, hidden)
        self.enc_t = enc.T
        self.w_out, self.b_out = f(net.output.weight).T, f(net.output.bias)
        self.w_pointer = f(net.pointer_query.weight).T @ enc.T  # (hidden, T)
        self.b_pointer = f(net.pointer_query.bias) @ enc.T
        self.bonus = float(net.emitted_bonus)
        self.mentions = mentions.numpy().astype(np.float64)  # (P, T)
        self.first = net.n_outputs - net.n_propositions
        self.max_depth = c.max_depth
        self.copy_base = np.full(net.n_propositions, float(net.unmentioned_score))
        self.mentioned = np.flatnonzero(self.mentions.any(axis=1))
        self.is_mentioned = self.mentions.any(axis=1).astype(np.float64)
        self.log_mask = np.where(self.mentions[self.mentioned] > 0, 0.0, -np.inf)  # (M, T)

    def __call__(self, history: np.ndarray, depth: np.ndarray, copy: np.ndarray,
                 emitted: np.ndarray, allowed: np.ndarray) -> np.ndarray:
        """(B, V) next-token log-probabilities; inputs as for `Seq2Seq.log_probs`, batch (B,)."""
        depth = np.minimum(depth, self.max_depth)
        remaining = np.minimum(((1.0 - emitted) @ self.is_mentioned).astype(int),
                               self.max_remaining)
        q = self.q_depth[depth] + self.q_copy[copy] + self.q_remaining[remaining]
        pre = self.h_depth[depth] + self.h_copy[copy] + self.h_remaining[remaining]
        for i in range(history.shape[1]):
            q += self.q_tokens[i][history[:, i]]
            pre += self.h_tokens[i][history[:, i]]
        scores = q @ self.enc_t
        attention = np.exp(scores - scores.max(axis=1, keepdims=True))
        attention /= attention.sum(axis=1, keepdims=True)
        hidden = np.tanh(pre + attention @ self.h_context)
        logits = hidden @ self.w_out + self.b_out
        pointer = hidden @ self.w_pointer + self.b_pointer
        pointer += self.bonus * np.minimum(emitted @ self.mentions, 1.0)
        copy_scores = np.tile(self.copy_base, (len(depth), 1))
        if len(self.mentioned):
            part = pointer[:, None, :] + self.log_mask  # (B, M, T)
            top = part.max(axis=2, keepdims=True)
            copy_scores[:, self.mentioned] = (top + np.log(np.exp(part - top).sum(
                axis=2, keepdims=True)))[..., 0]
        logits[:, self.first:] += copy_scores
        logits = np.where(allowed, logits, -np.inf)
        top = logits.max(axis=1, keepdims=True)
        return logits - top - np.log(np.exp(logits - top).sum(axis=1, keepdims=True))


class SemanticParser:
    """English -> postfix LTL for one environment: vocabulary, network and decoding."""

    def __init__(self, vocab: Vocabulary, config: ModelConfig | None = None,
                 network: Seq2Seq | None = None, info: dict | None = None):
        self.vocab = vocab
        self.config = config or ModelConfig()
        self.network = network or Seq2Seq(self.config, len(vocab.words), len(vocab.outputs),
                                          len(vocab.propositions))
        self.info = dict(info or {})
        self._bos = len(vocab.outputs)
        self._eos = vocab.output_index[EOS]
        self.matcher = vocab.matcher
        first = vocab.first_proposition
        kinds = [None if t == EOS else ltl.OPERAND if i >= first else ltl.token_kind(t)
                 for i, t in enumerate(vocab.outputs)]
        self._kinds = kinds
        self._change = [0 if k is None else ltl.DEPTH_CHANGE[k] for k in kinds]
        self._binary = [(i, t) for i, (t, k) in enumerate(zip(vocab.outputs, kinds))
                        if k == ltl.BINARY_OP]
        self._allowed = lru_cache(maxsize=None)(self._allowed_uncached)
        self._redundant = lru_cache(maxsize=1 << 16)(self._redundant_uncached)
        self._allowed_array = lru_cache(maxsize=None)(lambda d, n: self._allowed(d, n).numpy())

    # ------------------------------------------------------------------ input and grammar

    @property
    def is_general(self) -> bool:
        return self.vocab.is_general

    def with_landmarks(self, landmarks: Mapping[str, Sequence[str]]) -> "SemanticParser":
        """This parser reading an environment's landmark names: a general parser grounds its
        slots to them (the network is shared, not copied); a city parser keeps its own."""
        if not self.is_general:
            return self
        bound = copy.copy(self)
        bound.matcher = LandmarkMatcher(landmarks)
        return bound

    def encode_input(self, text: str, matcher: LandmarkMatcher | None = None) -> EncodedInput:
        """Normalise the text, find landmark mentions (with ``matcher``, else the parser's
        own), and build the network's input tensors. A general parser's k-th slot is the k-th
        distinct landmark mentioned; mentions past its slots are left out."""
        enc = encode_text(text, matcher or self.matcher, self.vocab.text_form)
        tokens = enc.tokens or (PAD,)
        ids = torch.tensor([self.vocab.word_index.get(w, 1) for w in tokens], dtype=torch.long)
        flags = torch.tensor([[float(p is not None), float(x)]
                              for p, x in zip(enc.landmarks, enc.inexact)] or [[0.0, 0.0]])
        first = self.vocab.first_proposition
        mask = np.ones(len(self.vocab.outputs), dtype=bool)
        if self.is_general:
            order = enc.mentioned[:self.vocab.slots]
            output_of = {p: first + k for k, p in enumerate(order)}
            mask[first + len(order):] = False
        else:
            output_of = {p: self.vocab.output_index[p] for p in enc.mentioned
                         if p in self.vocab.output_index}
        grounding = ({out: p for p, out in output_of.items()} if self.is_general
                     else dict(zip(range(first, len(self.vocab.outputs)),
                                   self.vocab.propositions)))
        mentions = torch.zeros(len(self.vocab.propositions), len(tokens))
        positions: dict[int, list[int]] = {}
        for i, prop in enumerate(enc.landmarks):
            if prop in output_of:
                mentions[output_of[prop] - first, i] = 1.0
                positions.setdefault(output_of[prop], []).append(i)
        return EncodedInput(enc, ids, flags, mentions, positions, grounding, mask)

    def _allowed_uncached(self, depth: int, length: int) -> torch.Tensor:
        kinds = ltl.allowed_kinds(depth, self.config.max_tokens - length)
        mask = torch.tensor([k in kinds if k is not None else depth == 1 for k in self._kinds])
        return mask

    def advance(self, state: DecoderState, token: int, inp: EncodedInput) -> DecoderState:
        """The decoder state after one more output token."""
        copy, emitted = state.copy_position, state.emitted
        if token >= self.vocab.first_proposition:
            emitted = emitted | {token}
            places = inp.positions.get(token)
            if places:
                later = [p for p in places if p > state.copy_position]
                copy = later[0] if later else places[0]
        written = inp.grounding.get(token) or self.vocab.outputs[token]
        return DecoderState(state.tokens + (token,), state.depth + self._change[token], copy,
                            emitted, ltl.stack_after(state.stack, written))

    def redundant_tokens(self, state: DecoderState) -> list[int]:
        """Binary operators that would make a node of the prefix's top two subformulas that
        says no more than one of them (`ltl.redundant`). Unary nodes stay allowed: F (F a & F b)
        is F a & F b, but it is the spelling the general model learned for it, and a unary
        node cannot start a repetition."""
        return self._redundant(state.stack[-2:]) if len(state.stack) > 1 else []

    def _redundant_uncached(self, top: tuple[ltl.Formula, ...]) -> list[int]:
        return [i for i, op in self._binary if ltl.redundant(op, *top)]

    def _step_inputs(self, states: Sequence[DecoderState], inp: EncodedInput):
        """Batch tensors for decoder steps after each given prefix."""
        k, t = self.config.history, inp.word_ids.shape[0]
        history = [([self._bos] * k + list(s.tokens))[-k:] for s in states]
        emitted = torch.zeros(len(states), len(self.vocab.propositions))
        first = self.vocab.first_proposition
        for row, s in enumerate(states):
            for tok in s.emitted:
                emitted[row, tok - first] = 1.0
        return (torch.tensor(history, dtype=torch.long),
                torch.tensor([s.depth for s in states], dtype=torch.long),
                torch.tensor([s.copy_position if s.copy_position >= 0 else t for s in states],
                             dtype=torch.long),
                emitted,
                torch.stack([self._allowed(s.depth, len(s.tokens)) for s in states])
                & torch.from_numpy(inp.output_mask))

    def token_ids(self, postfix: str, inp: EncodedInput) -> list[int]:
        """Output ids of a (grounded) postfix formula for this input; KeyError for a
        proposition the parser cannot output here."""
        if not self.is_general:
            return [self.vocab.output_index[t] for t in postfix.split()]
        slot = {p: out for out, p in inp.grounding.items()}
        return [slot[t] if ltl.is_proposition(t) else self.vocab.output_index[t]
                for t in postfix.split()]

    def grounded(self, tokens: Sequence[int], inp: EncodedInput) -> str:
        """The postfix formula of output ids, landmark tokens as the input's propositions."""
        return " ".join(inp.grounding.get(t) or self.vocab.outputs[t] for t in tokens)

    # ------------------------------------------------------------------ scoring and search

    def sequence_log_probs(self, inp: EncodedInput, sequences: Sequence[Sequence[int]],
                           states: torch.Tensor | None = None) -> torch.Tensor:
        """Log-probabilities of whole output sequences (each followed by <eos>), all steps in
        parallel; differentiable (for training)."""
        if states is None:
            states = self.network.encode(inp.word_ids, inp.flags)
        steps: list[DecoderState] = []
        targets: list[int] = []
        owner: list[int] = []
        for n, seq in enumerate(sequences):
            state = DecoderState()
            for tok in [*seq, self._eos]:
                steps.append(state)
                targets.append(tok)
                owner.append(n)
                if tok != self._eos:
                    state = self.advance(state, tok, inp)
        lp = self.network.log_probs(states, inp.mentions, *self._step_inputs(steps, inp))
        picked = lp.gather(1, torch.tensor(targets).unsqueeze(1)).squeeze(1)
        return torch.zeros(len(sequences)).index_add(0, torch.tensor(owner), picked)

    def _numpy_step_inputs(self, states: Sequence[DecoderState], t: int, mask: np.ndarray):
        """NumPy batch inputs for `StepScorer` after each given prefix."""
        k, first = self.config.history, self.vocab.first_proposition
        history = np.array([([self._bos] * k + list(s.tokens))[-k:] for s in states])
        emitted = np.zeros((len(states), len(self.vocab.propositions)))
        for row, s in enumerate(states):
            for tok in s.emitted:
                emitted[row, tok - first] = 1.0
        return (history, np.array([s.depth for s in states]),
                np.array([s.copy_position if s.copy_position >= 0 else t for s in states]),
                emitted, np.stack([self._allowed_array(s.depth, len(s.tokens)) for s in states])
                & mask)

    def beam_search(self, inp: EncodedInput, beam: int = 20, epsilon: float = 0.0,
                    rng: np.random.Generator | None = None) -> list[Candidate]:
        """Best complete formulas by log-probability, none with a redundant node
        (`redundant_tokens`). With epsilon > 0 (training), each beam slot is, with that
        probability, filled by a random allowed expansion instead of the next best one (Guu et
        al.'s randomised beam search). Runs without autograd, in NumPy."""
        if not inp.output_mask[self.vocab.first_proposition:].any():
            return []  # a general parser with no landmark named has nothing to say
        with torch.no_grad():
            scorer = StepScorer(self.network, self.network.encode(inp.word_ids, inp.flags),
                                inp.mentions)
        # Pruning can strand every prefix of a tiny budget or beam (`a a` with one token
        # left); then the search runs again without it, so there is always a formula.
        ranked = (self._search(scorer, inp, beam, epsilon, rng, prune=True)
                  or self._search(scorer, inp, beam, epsilon, rng, prune=False))
        return [Candidate(self.grounded(toks, inp), score) for score, toks in ranked]

    def _search(self, scorer: StepScorer, inp: EncodedInput, beam: int, epsilon: float,
                rng: np.random.Generator | None, prune: bool
                ) -> list[tuple[float, tuple[int, ...]]]:
        """The beam search proper: the `beam` best (score, tokens), best first."""
        t = inp.word_ids.shape[0]
        alive: list[tuple[float, DecoderState]] = [(0.0, DecoderState())]
        finished: list[tuple[float, tuple[int, ...]]] = []
        for _ in range(self.config.max_tokens + 1):
            prefixes = [s for _, s in alive]
            lp = scorer(*self._numpy_step_inputs(prefixes, t, inp.output_mask))
            for row, state in enumerate(prefixes if prune else ()):
                # pruned, not renormalised: a score stays the network's sequence log-probability,
                # and no other reading gains what the network gave a redundant spelling
                lp[row, self.redundant_tokens(state)] = -np.inf
            total = np.array([score for score, _ in alive])[:, None] + lp
            picks = _select(total.ravel(), beam, epsilon, rng)
            width = total.shape[1]
            next_alive = []
            for flat in picks:
                row, tok = divmod(int(flat), width)
                score = float(total[row, tok])
                if tok == self._eos:
                    finished.append((score, prefixes[row].tokens))
                else:
                    next_alive.append((score, self.advance(prefixes[row], tok, inp)))
            alive = next_alive
            finished.sort(key=lambda f: -f[0])
            if not alive or (len(finished) >= beam
                             and finished[beam - 1][0] >= max(s for s, _ in alive)):
                break
        return finished[:beam]

    def parse(self, text: str, beam: int = 20) -> list[Candidate]:
        """The n-best formulas for an instruction, best first, all well formed and each meaning
        something different: see `merge_equivalent`."""
        _one_blas_thread()
        self.network.eval()
        with torch.inference_mode():
            return merge_equivalent(self.beam_search(self.encode_input(text), beam))

    def mentions(self, text: str) -> list[str]:
        """Propositions of the landmarks the instruction names, in order of first mention."""
        return encode_text(text, self.matcher, self.vocab.text_form).mentioned

    # ------------------------------------------------------------------ files

    def save(self, directory: Path) -> None:
        """Write model.safetensors, config.json ({"kind": "seq2seq", ...}) and vocab.json."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        tensors = {k: v.detach().contiguous() for k, v in self.network.state_dict().items()}
        save_file(tensors, str(directory / MODEL_FILE))
        config = {"kind": "seq2seq", "model": asdict(self.config), **self.info}
        (directory / CONFIG_FILE).write_text(json.dumps(config, indent=1) + "\n")
        (directory / VOCAB_FILE).write_text(json.dumps(self.vocab.to_json(), indent=1) + "\n")

    @classmethod
    def load(cls, directory: Path) -> "SemanticParser":
        """Load a saved parser (no code is executed: JSON and safetensors only), every size
        and weight checked before use (ValueError naming the file and the problem)."""
        directory = Path(directory)
        try:
            config = read_model_json(directory / CONFIG_FILE)
            if not isinstance(config, dict) or config.get("kind") != "seq2seq":
                kind = config.get("kind") if isinstance(config, dict) else None
                raise ModelFileError(f"{directory / CONFIG_FILE}: kind is {kind!r}, not "
                                     "'seq2seq'")
            model_config = ModelConfig.from_json(config.get("model", {}),
                                                 str(directory / CONFIG_FILE))
            vocab = Vocabulary.from_json(read_model_json(directory / VOCAB_FILE))
            # Files saved before the remaining-count feature existed lack its (empty) table.
            missing = {"remaining_embedding.weight": torch.zeros(model_config.max_remaining + 1,
                                                                 0)}
            network = load_network(
                lambda: Seq2Seq(model_config, len(vocab.words), len(vocab.outputs),
                                len(vocab.propositions)),
                directory / MODEL_FILE, missing if model_config.remaining_dim == 0 else None)
        except (ValueError, KeyError) as exc:
            raise ValueError(f"cannot load a seq2seq parser from {directory}: {exc}") from exc
        info = {k: v for k, v in config.items() if k not in ("kind", "model")}
        return cls(vocab, model_config, network=network.eval(), info=info)


MEMBER_PREFIX = "member-"
"""A model folder holds its first member's files; each further member of its ensemble is a
folder member-<k> inside it (k = 1, 2, ...; e.g. ``ltl-train --seed k``)."""
TRAINED_FOR = ("environment", "test_map", "train_maps")
"""The config entries that say what a parser was trained for: an ensemble's members agree."""


def member_dirs(model_dir: Path) -> list[Path]:
    """A model folder's members (`MEMBER_PREFIX`): the folder itself, then member-1, member-2..."""
    model_dir = Path(model_dir)
    found = {}
    for path in model_dir.glob(MEMBER_PREFIX + "*"):
        number = path.name.removeprefix(MEMBER_PREFIX)
        if not (path.is_dir() and number.isdigit() and int(number) >= 1):
            raise ValueError(f"{path}: a further ensemble member is a folder member-<k>, "
                             "k = 1, 2, ...")
        found[int(number)] = path
    return [model_dir] + [found[k] for k in sorted(found)]


class Ensemble:
    """Independently trained parsers (same data and dev split, so the same vocabulary;
    different initialisation and shuffling seeds) read as one: an instruction's candidates are
    the union of the members' n-best lists, each scored by the members' mean log-probability of
    it (teacher-forced: a formula one member missed is still scored by it), then merged by
    meaning as one parser's n-best is (`merge_equivalent`). Members disagree most where the map
    is new, and the mean keeps a reading only one of them is sure of from winning alone. Not
    for general parsers, whose slots each member would have to ground per map."""

    def __init__(self, members: Sequence[SemanticParser]):
        if not members:
            raise ValueError("an ensemble needs at least one member")
        if len(members) > 1 and any(m.is_general for m in members):
            raise ValueError("general parsers are not ensembled: a member's slots are grounded "
                             "per map")
        vocab = members[0].vocab.to_json()
        for k, member in enumerate(members[1:], 1):
            if member.vocab.to_json() != vocab:
                raise ValueError(f"member {k} has another vocabulary than member 0: members "
                                 "must be trained on the same data and split")
        self.members = list(members)
        self.vocab = members[0].vocab
        self.info = members[0].info

    @classmethod
    def load(cls, model_dir: Path) -> "Ensemble":
        """A folder's ensemble (`member_dirs`), each member loaded and checked as a saved parser
        is (`SemanticParser.load`: JSON and safetensors only); all trained for the same thing
        (`TRAINED_FOR`)."""
        dirs = member_dirs(model_dir)
        members = [SemanticParser.load(path) for path in dirs]
        trained = [tuple(m.info.get(k) for k in TRAINED_FOR) for m in members]
        if any(t != trained[0] for t in trained):
            raise ValueError(f"{model_dir}: its members were trained for different things: "
                             + "; ".join(f"{p}: {dict(zip(TRAINED_FOR, t))}"
                                         for p, t in zip(dirs, trained)))
        return cls(members)

    def parse(self, text: str, beam: int = 20) -> list[Candidate]:
        """The n-best formulas, best mean log-probability first (a lone member: its own)."""
        if len(self.members) == 1:
            return self.members[0].parse(text, beam)
        _one_blas_thread()  # as `SemanticParser.parse`
        for member in self.members:
            member.network.eval()
        with torch.inference_mode():
            inputs = [m.encode_input(text) for m in self.members]
            proposed = list(dict.fromkeys(c.postfix for m, inp in zip(self.members, inputs)
                                          for c in m.beam_search(inp, beam)))
            if not proposed:
                return []
            total = sum(m.sequence_log_probs(inp, [m.token_ids(p, inp) for p in proposed])
                        for m, inp in zip(self.members, inputs))
        mean = (total / len(self.members)).tolist()
        return merge_equivalent([Candidate(p, s) for p, s in zip(proposed, mean)])

    def mentions(self, text: str) -> list[str]:
        return self.members[0].mentions(text)


def load_seq2seq(model_dir: Path) -> SemanticParser | Ensemble:
    """The seq2seq parser saved in ``model_dir``, or the `Ensemble` of it and its member-<k>
    folders when it has any."""
    ensemble = Ensemble.load(model_dir)
    return ensemble.members[0] if len(ensemble.members) == 1 else ensemble


def meaning(f: ltl.Formula) -> ltl.Formula:
    """One value per reading as far as `ltl.simplify` sees it (F G F x, G F x, F G x ...: on
    finite traces all "end at x"). Recurrences (G F x: `ltl.semantics` infinite) are taken by
    their infinite-trace normal form (`ltl.nnf`) instead: the LTLf simplification would make a
    patrol "end at x"."""
    return ltl.nnf(f) if ltl.semantics(f) == ltl.INFINITE else ltl.simplify(f)


def merge_equivalent(candidates: Sequence[Candidate]) -> list[Candidate]:
    """Candidates of one `meaning` become one, written in its simplest form (a recurrence or a
    constant: its shortest spelling) and scored by its likeliest spelling, so the n-best shows
    real alternatives.
    (Summing the spellings' probabilities instead was measured: it promotes anchored readings
    that the start does not satisfy, and lost 0.2 points of dev goal accuracy on average.)"""
    best: dict[ltl.Formula, float] = {}
    spelling: dict[ltl.Formula, str] = {}
    for c in candidates:
        written = ltl.parse_postfix(c.postfix)
        key = meaning(written)
        if ltl.semantics(written) == ltl.INFINITE or key in (ltl.TRUE, ltl.FALSE):
            shown = spelling.get(key, c.postfix)
            spelling[key] = min(shown, c.postfix, key=lambda p: len(p.split()))
        else:
            spelling[key] = ltl.to_postfix(key)
        best[key] = max(best.get(key, -np.inf), c.score)
    return [Candidate(spelling[key], score)
            for key, score in sorted(best.items(), key=lambda kv: -kv[1])]


@lru_cache(maxsize=None)
def _one_blas_thread() -> None:
    """Parsing runs on one core: the decoder's matrix products are tiny, and BLAS worker
    threads only add hand-off latency (p50 8 ms instead of 4 ms here). Set once per process."""
    threadpool_limits(1, user_api="blas")


def _select(scores: np.ndarray, k: int, epsilon: float,
            rng: np.random.Generator | None) -> list[int]:
    """Indices of the k best finite scores; with probability epsilon per slot, a random one."""
    valid = np.flatnonzero(np.isfinite(scores))
    if len(valid) <= k:
        return list(valid[np.argsort(-scores[valid], kind="stable")])
    order = valid[np.argsort(-scores[valid], kind="stable")]
    if epsilon <= 0.0 or rng is None:
        return list(order[:k])
    chosen: list[int] = []
    taken: set[int] = set()
    best = iter(order)
    for _ in range(k):
        if rng.random() < epsilon:
            pick = int(valid[rng.integers(len(valid))])
            while pick in taken:  # len(valid) > k, so a free one exists
                pick = int(valid[rng.integers(len(valid))])
        else:
            pick = next(int(i) for i in best if i not in taken)
        chosen.append(pick)
        taken.add(pick)
    return chosen
