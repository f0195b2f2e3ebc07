"""vibly's hovership (github:sheim/vibly, ``models/hovership.py``): a one-dimensional ship
above a planet whose pull grows near the surface; thrust is the action
(``dynamics``, ``problem``; docs/viability.md)."""
