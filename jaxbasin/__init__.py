"""jaxbasin: basins of attraction and balance of hybrid systems from batched tabular RL.

Stages (one direction of flow): ``systems`` → ``simulate`` → ``learn`` → ``basins`` →
``experiments`` / ``plots`` / ``cli``. After E.A.C.S. Peeters, *Legged locomotion: towards
reinforcement learning dynamics interpretation*, TU Eindhoven DCT 2009.33.
"""

__version__ = "0.1.0"
