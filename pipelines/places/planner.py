"""Where to point the pan camera next: the MDP next-best-view planner and the three baseline policies.

MDP (Matez-Bandera et al., KBS 2022): the state is (path step, pan angle), the actions are pan moves the
unit can make within one step (±`pan_speed_deg_s`·Δt), the reward of a state is the expected entropy
reduction of the category of the place the robot is in at that step from the cells the camera would see
(viewmodel.ViewModel, weighted by `information_gain` of the place's current belief), and the value
V_k(a) = R_k(a) + γ·max over reachable a' of V_{k+1}(a') is solved exactly by dynamic programming over a
finite horizon of the upcoming path; only the first move is made, and the plan is redone at every step.

Baselines: `fixed` (always straight ahead), `rotating` (sweeps the whole pan range back and forth at full
speed), `explore` (greedy: the reachable angle that sees the most still-unseen floor of any place,
whatever is known about the places).
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import maximum_filter1d

from pipelines.core.angles import wrap_angle
from pipelines.core.categorical import entropy, normalize
from pipelines.places.viewmodel import BEARING_BIN_DEG, ViewModel

POLICIES = ("mdp", "fixed", "rotating", "explore")


class PanSpace:
    """The discrete pan angles (rad, robot frame, 0 = ahead, counter-clockwise positive) and how far the
    unit can turn per step, in bins."""

    def __init__(self, config: dict, step_s: float):
        limit, step = config["pan_range_deg"] / 2, config["pan_bin_deg"]
        n = int(np.floor(limit / step))
        self.angles = np.radians(np.arange(-n, n + 1) * step)
        self.max_move = max(1, int(np.floor(config["pan_speed_deg_s"] * step_s / step + 1e-9)))
        centres = -np.pi + (np.arange(round(360 / BEARING_BIN_DEG)) + 0.5) * np.radians(BEARING_BIN_DEG)
        half = np.radians(config["fov_deg"]) / 2
        self.fov = (np.abs(wrap_angle(centres[None, :] - self.angles[:, None])) <= half).astype(np.float64)
        self.centre = n

    def nearest(self, angle: float) -> int:
        return int(np.argmin(np.abs(self.angles - angle)))

    def reachable(self, a: int) -> np.ndarray:
        return np.arange(max(0, a - self.max_move), min(len(self.angles), a + self.max_move + 1))


def label_model(likelihood_rows: np.ndarray) -> np.ndarray:
    """(V, C) P(next object's label | category) from a knowledge base's rows over a vocabulary: each
    category's column of λ normalized over the labels."""
    lam = np.asarray(likelihood_rows, np.float64)
    return lam / lam.sum(axis=0, keepdims=True)


def information_gain(belief: np.ndarray, label_given_category: np.ndarray, unusual: float) -> np.ndarray:
    """Expected entropy reduction H(b) − E_l H(b | l) of each belief row (P, C) from one more object whose
    label l ~ Σ_c b(c) P(l | c); the update uses λ mixed with `unusual` uniform as the categorizer does."""
    b = normalize(belief)
    P = label_given_category  # (V, C)
    lam = (1 - unusual) * P / P.sum(axis=1, keepdims=True) + unusual / P.shape[1]
    pred = b @ P.T  # (P, V) predictive of the label
    post = normalize(b[:, None, :] * lam[None])  # (P, V, C)
    return entropy(b) - (pred * entropy(post)).sum(axis=1)


def dp_values(R: np.ndarray, space: PanSpace, discount: float) -> np.ndarray:
    """V (H + 1, A): V_k(a) = R_k(a) + γ max_{|a' − a| ≤ m} V_{k+1}(a'), V_H = 0 (finite-horizon DP)."""
    H, A = R.shape
    V = np.zeros((H + 1, A))
    for k in range(H - 1, -1, -1):
        V[k] = R[k] + discount * maximum_filter1d(V[k + 1], 2 * space.max_move + 1, mode="nearest")
    return V


class Policy:
    """Chooses the pan of path step k + 1 from the pan at step k; `gain` is the per-place information
    weight (the MDP's; the others ignore it)."""

    def __init__(self, name: str, space: PanSpace, model: ViewModel, config: dict):
        if name not in POLICIES:
            raise ValueError(f"unknown policy {name!r}")
        self.name, self.space, self.model, self.config = name, space, model, config
        self.direction = 1

    def next_pan(self, k: int, a: int, gain: np.ndarray) -> int:
        last = len(self.model.steps) - 1
        if self.name == "fixed" or k >= last:
            return min(self.space.reachable(a), key=lambda i: abs(i - self.space.centre))
        if self.name == "rotating":
            nxt = a + self.direction * self.space.max_move
            if not 0 <= nxt < len(self.space.angles):
                self.direction = -self.direction
                nxt = a + self.direction * self.space.max_move
            return int(np.clip(nxt, 0, len(self.space.angles) - 1))
        if self.name == "explore":
            R = self.space.fov @ self.model.bin_weights(k + 1, np.ones(len(gain)), place_only=False)
            options = self.space.reachable(a)
            return int(options[np.argmax(R[options])])
        H = min(int(self.config["horizon"]), last - k)
        R = np.stack(
            [
                self.space.fov @ self.model.bin_weights(k + 1 + h, gain, self.config["current_place_only"])
                for h in range(H)
            ]
        )
        V = dp_values(R, self.space, float(self.config["discount"]))
        options = self.space.reachable(a)
        best = options[np.argmax(V[0][options])]
        if V[0][best] <= 1e-12:  # nothing left to learn ahead: come back to looking forward
            return min(options, key=lambda i: abs(i - self.space.centre))
        return int(best)
