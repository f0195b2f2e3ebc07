"""The spring-loaded inverted pendulum (SLIP) of vibly (github:sheim/vibly,
``models/slip.py``): apex-to-apex map on one energy level, the angle of attack as the
action (``dynamics``, ``problem``; docs/viability.md)."""
