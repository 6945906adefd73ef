"""The random streams of training: one generator per seed, uniforms in episode order.

Seed ``s`` draws from its own generator, built from the first child of
``np.random.SeedSequence(s)`` (the second is evaluation's), a fixed number of uniforms per
episode, whatever the other seeds do; so seed ``s`` gives the same numbers alone or among 500
others, in any seed range, and a resumed run the same numbers as an uninterrupted one
(docs/learning.md, "Seeds").
"""

from __future__ import annotations

from typing import Any

import numpy as np

RNG_BUFFER_BYTES = 32 << 20   # uniforms drawn ahead, all seeds together
MAX_RNG_CHUNK = 16            # episodes drawn ahead per generator call


def seed_sequences(seed: int) -> tuple[np.random.SeedSequence, np.random.SeedSequence]:
    """The streams of one seed: (training, evaluation), children of SeedSequence(seed)."""
    train, evaluate = np.random.SeedSequence(seed).spawn(2)
    return train, evaluate


def generator(ss: np.random.SeedSequence) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(ss))


class UniformStream:
    """The uniforms of every episode, ``[H, k, S*n]`` for episode ``e``: seed ``s`` draws
    ``H * k * n`` doubles per episode from its own generator, in episode order. Episodes
    are drawn a chunk ahead (the values do not depend on how draws are grouped);
    :meth:`states_at` gives the generators' exact states at an episode boundary."""

    def __init__(self, gens: list[np.random.Generator], H: int, k: int, n: int,
                 first_episode: int):
        self.gens, self.H, self.k, self.n = gens, H, k, n
        self.per = H * k * n
        S = len(gens)
        self.chunk = int(max(1, min(MAX_RNG_CHUNK, RNG_BUFFER_BYTES // (8 * S * self.per))))
        self.buf = np.empty((S, self.chunk * self.per))
        self.start = first_episode     # episode of buf's first block
        self.filled = 0                # episodes in buf
        self.start_states: list[dict[str, Any]] = []

    def _fill(self, e: int) -> None:
        """Have episode ``e`` in the buffer (drawing the next chunk if it is the next)."""
        if not self.start <= e < self.start + self.filled:
            if e != self.start + self.filled:
                raise AssertionError("episodes are drawn in order")  # pragma: no cover
            self.start_states = [dict(g.bit_generator.state) for g in self.gens]
            for s, g in enumerate(self.gens):
                g.random(out=self.buf[s])
            self.start, self.filled = e, self.chunk

    def episode(self, e: int) -> np.ndarray:
        return self.episodes(e, 1)

    def episodes(self, e: int, count: int) -> np.ndarray:
        """The uniforms of episodes ``e .. e + count - 1``, ``[H, k, S*count*n]``, columns
        (seed, episode, agent): in one copy where the buffer holds them all."""
        H, k, n, S = self.H, self.k, self.n, len(self.gens)
        self._fill(e)
        if e + count > self.start + self.filled:   # across a refill: episode by episode
            parts = [self.episodes(e + b, 1).reshape(H, k, S, n) for b in range(count)]
            return np.stack(parts, axis=3).reshape(H, k, S * count * n)
        j = e - self.start
        block = self.buf[:, j * self.per:(j + count) * self.per].reshape(S, count, H, k, n)
        return np.ascontiguousarray(block.transpose(2, 3, 0, 1, 4)).reshape(
            H, k, S * count * n)

    def states_at(self, e: int) -> list[dict[str, Any]]:
        """Every generator's state just before the draws of episode ``e``."""
        if self.filled == 0 or e == self.start + self.filled:
            return [dict(g.bit_generator.state) for g in self.gens]
        out = []
        for st in self.start_states:
            bg = np.random.PCG64()
            bg.state = st  # type: ignore[assignment]
            g = np.random.Generator(bg)
            if e > self.start:
                g.random((e - self.start) * self.per)
            out.append(dict(bg.state))
        return out
