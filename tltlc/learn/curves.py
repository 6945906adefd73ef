"""Per episode and seed, what training episodes did: ``curves.npz``'s arrays."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SUCCESS_WINDOW = 100          # episodes in the progress bar's success rate


@dataclass
class Curves:
    outcome: np.ndarray   # int8 [E, S]: +1 success, -1 trap, 0 otherwise
    length: np.ndarray    # [E, S] steps
    last_q: np.ndarray    # [E, S] FSPA state at the end

    @classmethod
    def empty(cls, E: int, S: int, horizon: int, Q: int) -> Curves:
        def small(m: int) -> type:
            return np.int16 if m < 1 << 15 else np.int32

        return cls(np.zeros((E, S), dtype=np.int8), np.zeros((E, S), dtype=small(horizon)),
                   np.zeros((E, S), dtype=small(Q)))

    def record(self, e: int, env, final: np.ndarray, trap: np.ndarray, rounds: int = 1
               ) -> None:
        """Episodes ``e .. e + rounds - 1`` from the environment's rows ``(seed, copy)``."""
        S = self.outcome.shape[1]
        q = env.q.reshape(S, rounds)
        t = env.t.reshape(S, rounds)
        for b in range(rounds):
            qb = q[:, b]
            self.outcome[e + b] = final[qb].astype(np.int8) - trap[qb].astype(np.int8)
            self.length[e + b] = t[:, b]
            self.last_q[e + b] = qb

    def arrays(self, upto: int) -> dict[str, np.ndarray]:
        return {"outcome": self.outcome[:upto], "length": self.length[:upto],
                "last_q": self.last_q[:upto]}


def success_rate(curves: Curves, e: int) -> float:
    if e == 0:
        return 0.0
    return float((curves.outcome[max(0, e - SUCCESS_WINDOW):e] == 1).mean())
