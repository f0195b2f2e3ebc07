"""Body-segment parameters for the multibody walkers (thesis §2.3.2–2.3.3).

The thesis models the four-link and seven-link walkers (Fig. 2.3, 2.4) but gives no masses,
lengths or inertias. We take them from the standard anthropometric table:

    D. A. Winter, *Biomechanics and Motor Control of Human Movement*, 4th ed., Wiley, 2009,
    ch. 4: Table 4.1 (segment mass / total body mass, centre of mass / segment length from
    the proximal end, radius of gyration about the centre of mass / segment length) and
    Fig. 4.1 (segment lengths as fractions of body height H, after Drillis & Contini 1966).

scaled to a stated body (default 75 kg, 1.80 m). The rows used:

=============  ==========================================  ======  =========  =========
segment        landmarks (proximal / distal)               mass    CoM prox.  r_g (CoM)
=============  ==========================================  ======  =========  =========
HAT            greater trochanter / glenohumeral joint     0.678   0.626      0.496
thigh          greater trochanter / femoral condyles       0.100   0.433      0.323
leg (shank)    femoral condyles / medial malleolus         0.0465  0.433      0.302
foot and leg   femoral condyles / medial malleolus         0.061   0.606      0.416
foot           lateral malleolus / head metatarsal II      0.0145  0.50       0.475
=============  ==========================================  ======  =========  =========

(HAT = head, arms and trunk, one rigid body here: the walkers' torso.) Lengths (Fig. 4.1):
glenohumeral joint at 0.818 H, greater trochanter (hip) at 0.530 H, knee at 0.285 H, ankle
at 0.039 H above the sole; foot length 0.152 H. So HAT 0.288 H, thigh 0.245 H, leg (knee to
ankle) 0.246 H.

What is ours (Winter gives no such numbers): the four-link walker's shank ends in a point
foot on the sole, so its length is the knee height 0.285 H and it carries Winter's "foot and
leg" mass, centre of mass and radius of gyration (the two latter are fractions of the leg
length 0.246 H, as in the table); the seven-link walker's foot is a rigid triangle ankle /
heel / toe with the heel 0.039 H below and ``HEEL_FRACTION`` = 0.25 of the foot length behind
the ankle, the toe 0.039 H below and the remaining 0.75 of the foot length in front, and
the foot's centre of mass halfway from the ankle to the toe point (Winter: halfway from the
malleolus to the metatarsal head); the masses are renormalized so the segments add up to
the stated body mass (Winter's rows add up to 1.0 for the seven-link body and to 1.0 for
the four-link body with "foot and leg" in place of leg + foot: 0.678 + 2 (0.1 + 0.061) =
1.0).

All functions return plain Python floats (SI units: kg, m, kg m²), so they can fill the
default fields of a parameter dataclass without starting JAX.
"""

from __future__ import annotations

from dataclasses import dataclass

from jaxbasin.core.system import check_range

#: The table's citation, shown by ``jaxbasin systems``.
SOURCE = ("Winter (2009), Biomechanics and Motor Control of Human Movement, 4th ed., "
          "Table 4.1 and Fig. 4.1")

#: Winter Table 4.1: (mass fraction, CoM from proximal / length, r_g about CoM / length).
WINTER_SEGMENTS = {
    "hat": (0.678, 0.626, 0.496),
    "thigh": (0.100, 0.433, 0.323),
    "leg": (0.0465, 0.433, 0.302),
    "foot_and_leg": (0.061, 0.606, 0.416),
    "foot": (0.0145, 0.50, 0.475),
}

#: Winter Fig. 4.1: landmark heights / body height H.
WINTER_HEIGHTS = {"shoulder": 0.818, "hip": 0.530, "knee": 0.285, "ankle": 0.039}
#: Winter Fig. 4.1: foot length / H.
WINTER_FOOT_LENGTH = 0.152
#: Ours: the heel's distance behind the ankle as a fraction of the foot length.
HEEL_FRACTION = 0.25

#: The default body (ours): 75 kg, 1.80 m.
DEFAULT_MASS = 75.0
DEFAULT_HEIGHT = 1.80


@dataclass(frozen=True)
class Segment:
    """One rigid segment: ``mass`` (kg), ``length`` (m, proximal joint to distal point),
    ``com`` (m, distance of the centre of mass from the proximal joint along the segment),
    ``inertia`` (kg m², about the centre of mass, out of the sagittal plane)."""

    mass: float
    length: float
    com: float
    inertia: float


def _segment(name: str, body_mass: float, length: float, table_length: float | None = None):
    fraction, com, gyration = WINTER_SEGMENTS[name]
    ref = length if table_length is None else table_length
    mass = fraction * body_mass
    return Segment(mass, length, com * ref, mass * (gyration * ref) ** 2)


def _check_body(body_mass: float, height: float) -> None:
    check_range("body_mass", body_mass, 1.0, 500.0)
    check_range("height", height, 0.3, 3.0)


def four_link_segments(body_mass: float = DEFAULT_MASS, height: float = DEFAULT_HEIGHT):
    """Torso (HAT), thigh and shank (point foot) of the four-link walker (thesis Fig. 2.3).

    Args:
      body_mass: kg, in [1, 500]; height: m, in [0.3, 3].

    Returns:
      ``{"torso", "thigh", "shank"}`` -> ``Segment``; the torso's length runs hip to
      shoulder, the shank's knee to sole (module docstring)."""
    _check_body(body_mass, height)
    h = WINTER_HEIGHTS
    torso = _segment("hat", body_mass, (h["shoulder"] - h["hip"]) * height)
    thigh = _segment("thigh", body_mass, (h["hip"] - h["knee"]) * height)
    shank = _segment("foot_and_leg", body_mass, h["knee"] * height,
                     table_length=(h["knee"] - h["ankle"]) * height)
    total = torso.mass + 2 * (thigh.mass + shank.mass)
    return {k: _renormalized(s, body_mass / total) for k, s in
            (("torso", torso), ("thigh", thigh), ("shank", shank))}


def seven_link_segments(body_mass: float = DEFAULT_MASS, height: float = DEFAULT_HEIGHT):
    """Torso, thigh, shank (knee to ankle) and foot of the seven-link walker (Fig. 2.4).

    Returns:
      ``{"torso", "thigh", "shank", "foot"}`` -> ``Segment`` plus ``"foot_geometry"``:
      ``(heel_back, toe_front, ankle_height)`` in m. The foot's ``length`` is the ankle-toe
      distance along the sole, its ``com`` the distance of its centre of mass from the ankle
      (module docstring)."""
    _check_body(body_mass, height)
    h = WINTER_HEIGHTS
    torso = _segment("hat", body_mass, (h["shoulder"] - h["hip"]) * height)
    thigh = _segment("thigh", body_mass, (h["hip"] - h["knee"]) * height)
    shank = _segment("leg", body_mass, (h["knee"] - h["ankle"]) * height)
    foot_length = WINTER_FOOT_LENGTH * height
    heel_back = HEEL_FRACTION * foot_length
    toe_front = foot_length - heel_back
    ankle_height = h["ankle"] * height
    diagonal = (toe_front ** 2 + ankle_height ** 2) ** 0.5  # malleolus to toe point
    foot = _segment("foot", body_mass, diagonal)
    total = torso.mass + 2 * (thigh.mass + shank.mass + foot.mass)
    scale = body_mass / total
    out = {k: _renormalized(s, scale) for k, s in
           (("torso", torso), ("thigh", thigh), ("shank", shank), ("foot", foot))}
    out["foot_geometry"] = (heel_back, toe_front, ankle_height)
    return out


def _renormalized(seg: Segment, scale: float) -> Segment:
    return Segment(seg.mass * scale, seg.length, seg.com, seg.inertia * scale)
