"""Q-learning parameters (thesis §4.3, §5.1; docs/learning.md), validated at the boundary."""

from __future__ import annotations

from jaxbasin.core.pytree import pytree_dataclass, static_field
from jaxbasin.core.system import GOAL, check_range

#: How colliding TD errors are summed (``jaxbasin.learn.updates.apply_updates``).
UPDATE_RULES = ("scatter", "sorted")


@pytree_dataclass
class QConfig:
    """Learning parameters (a pytree: numbers are leaves, counts and schemes are static).

    Args:
      alpha: step size α in (0, 1].
      gamma: discount γ in (0, 1]; γ = 1 is allowed for these episodic tasks (§4.2).
      explore: ε of epsilon-greedy (eq. 4.3), the probability of a random action, in [0, 1].
      reward: r, earned on reaching the goal; must exceed ``eps`` (Def. 5.1).
      eps: basin threshold (Conjecture 5.1); must be >= ``init_max``.
      init_max: initial values are uniform on [0, init_max).
      horizon: decisions per episode (static).
      batch: episodes advanced together (static).
      reward_schemes: per table, the end statuses that earn the reward (static).
      seed_episodes: how many leading episodes follow the heuristic policy (static).
      update_rule: how colliding TD errors are summed, "scatter" or "sorted" (static; see
        ``apply_updates``).
    """

    alpha: float = 0.5
    gamma: float = 1.0
    explore: float = 0.2
    reward: float = 1.0
    eps: float = 0.01
    init_max: float = 0.01
    horizon: int = static_field(10)
    batch: int = static_field(4096)
    reward_schemes: tuple[tuple[int, ...], ...] = static_field(((GOAL,),))
    seed_episodes: int = static_field(0)
    update_rule: str = static_field("scatter")

    def __post_init__(self):
        if self.update_rule not in UPDATE_RULES:
            raise ValueError(f"update_rule must be one of {UPDATE_RULES}, got "
                             f"{self.update_rule!r}")
        check_range("alpha", self.alpha, 0.0, 1.0, low_open=True)
        check_range("gamma", self.gamma, 0.0, 1.0, low_open=True)
        check_range("explore", self.explore, 0.0, 1.0)
        check_range("init_max", self.init_max, 0.0, 1e30, low_open=True)
        if not float(self.eps) >= float(self.init_max):
            raise ValueError(
                f"eps must be >= init_max (values above eps must come from rewards, Def. 5.1),"
                f" got eps={self.eps} below the initial values' bound init_max={self.init_max}")
        if not float(self.reward) > float(self.eps):
            raise ValueError(f"reward must exceed eps (Def. 5.1), got reward={self.reward}, "
                             f"eps={self.eps}")
        for name in ("horizon", "batch"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        worth = float(self.reward) * float(self.gamma) ** self.horizon
        if worth <= float(self.eps):
            raise ValueError(
                f"with gamma={self.gamma} a reward {self.horizon} decisions away is worth "
                f"{worth:.3g} <= eps={self.eps}: raise gamma or reward, or lower eps")
        if len(self.reward_schemes) < 1:
            raise ValueError("reward_schemes must name at least one table")
        if not isinstance(self.seed_episodes, int) or self.seed_episodes < 0:
            raise ValueError(f"seed_episodes must be an integer >= 0, got {self.seed_episodes}")

    @property
    def n_tables(self) -> int:
        return len(self.reward_schemes)
