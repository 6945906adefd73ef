"""Per episode and seed, what training episodes did: ``curves.npz``'s arrays.

``outcome``, ``length`` and ``last_q`` say how each episode ended; ``shaped_return``,
``entropy`` and ``loss`` (float32, NaN where a learner has no such number, and in the rows
of runs written before they existed) are the learner's diagnostics of the same episode
(docs/learning.md, "Diagnostics"). Reading them never changes a learning number: the
learners compute them from what they recorded anyway, after their update.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SUCCESS_WINDOW = 100          # episodes in the progress bar's success rate

# the learners' per-episode diagnostics (float32 [E, S], NaN where absent)
STAT_KEYS = ("shaped_return", "entropy", "loss")
ENTROPY_EVERY = 10   # policy graphs: the entropy of every 10th round only (a log per decision)


@dataclass
class Curves:
    outcome: np.ndarray         # int8 [E, S]: +1 success, -1 trap, 0 otherwise
    length: np.ndarray          # [E, S] steps
    last_q: np.ndarray          # [E, S] FSPA state at the end
    shaped_return: np.ndarray   # float32 [E, S]: the episode's reward, summed, agents' mean
    entropy: np.ndarray         # float32 [E, S]: mean policy entropy of its decisions (nats)
    loss: np.ndarray            # float32 [E, S]: the loss of the update it was learned in

    @classmethod
    def empty(cls, E: int, S: int, horizon: int, Q: int) -> Curves:
        def small(m: int) -> type:
            return np.int16 if m < 1 << 15 else np.int32 if m < 1 << 31 else np.int64

        def nan() -> np.ndarray:
            return np.full((E, S), np.nan, dtype=np.float32)

        return cls(np.zeros((E, S), dtype=np.int8), np.zeros((E, S), dtype=small(horizon)),
                   np.zeros((E, S), dtype=small(Q)), nan(), nan(), nan())

    def record(self, e: int, env, final: np.ndarray, trap: np.ndarray, rounds: int = 1,
               stats: dict[str, np.ndarray] | None = None) -> None:
        """Episodes ``e .. e + rounds - 1`` from the environment's rows ``(seed, copy)``,
        and the learner's ``stats`` of them (:data:`STAT_KEYS`, each ``[S, rounds]`` or
        ``[S, 1]``; a missing key stays NaN)."""
        S = self.outcome.shape[1]
        q = env.q.reshape(S, rounds)
        t = env.t.reshape(S, rounds)
        for b in range(rounds):
            qb = q[:, b]
            self.outcome[e + b] = final[qb].astype(np.int8) - trap[qb].astype(np.int8)
            self.length[e + b] = t[:, b]
            self.last_q[e + b] = qb
        for key, v in (stats or {}).items():
            v = np.broadcast_to(np.asarray(v).reshape(S, -1), (S, rounds))
            getattr(self, key)[e:e + rounds] = v.T

    def arrays(self, upto: int) -> dict[str, np.ndarray]:
        return {"outcome": self.outcome[:upto], "length": self.length[:upto],
                "last_q": self.last_q[:upto],
                **{k: getattr(self, k)[:upto] for k in STAT_KEYS}}


def success_rate(curves: Curves, e: int) -> float:
    if e == 0:
        return 0.0
    return float((curves.outcome[max(0, e - SUCCESS_WINDOW):e] == 1).mean())


def seq_sum(x: np.ndarray, axis: int) -> np.ndarray:
    """The sum along ``axis`` added strictly in order (``np.add.accumulate``), so that a
    column's sum never depends on the array's other dimensions (``np.sum`` may pair terms
    differently for another shape) and trailing zeros change nothing: what keeps a seed's
    diagnostics the same alone, in a batch and in any shard."""
    if x.shape[axis] == 0:
        return np.zeros(x.shape[:axis] + x.shape[axis + 1:])
    return np.take(np.add.accumulate(x, axis=axis), -1, axis=axis)


def decision_entropy(weights: np.ndarray, total: np.ndarray) -> np.ndarray:
    """The entropy (nats, float32) of ``P = weights / total`` per decision: ``weights
    [T, K, C]`` (the unnormalized probabilities a learner sampled with, choices along
    axis 1, at most 1, zeros for choices of probability 0), ``total [T, C]``:
    ``H = log total - sum_k weights_k log weights_k / total``. In float32 (elementwise,
    choices added in order), a diagnostic's precision at a fraction of the cost."""
    w = weights.astype(np.float32)
    wlogw = np.log(w + np.float32(1e-30))    # log 0 -> a finite number, times 0 = 0
    wlogw *= w
    acc = wlogw[:, 0].copy()
    for k in range(1, wlogw.shape[1]):
        acc += wlogw[:, k]
    z = total.astype(np.float32)
    return np.log(z) - acc / z
