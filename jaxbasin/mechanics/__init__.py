"""Complementarity Lagrangian mechanics (thesis §2.2): equations of motion by automatic
differentiation (``lagrangian``) and unilateral contacts with impact and friction laws in
prox form (``contacts``). The time-stepper that integrates them is
``jaxbasin.simulate.timestepping``."""

from jaxbasin.mechanics.contacts import ContactLaw, ContactSystem
from jaxbasin.mechanics.lagrangian import bias_forces, mass_matrix, smooth_forces

__all__ = ["ContactLaw", "ContactSystem", "bias_forces", "mass_matrix", "smooth_forces"]
