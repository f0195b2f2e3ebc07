"""Contact configurations of a system with c contacts, and the balance subtasks between them
(thesis §6.3, Proposition 6.1, Fig. 6.14–6.15; docs/balance.md).

A *configuration* is the set of closed contacts, written as the time-stepper's bitmask
(bit i set when contact i is closed, ``jaxbasin.mechanics.contacts.contact_bitmask``). A
configuration is a *fall* when it closes one of the ``fall`` contacts (§6.3: "falling states
can reasonably be defined as the closure of some particular contacts"). Balance in one
transition (Proposition 6.1) is: from the current non-fall configuration i, some non-fall
configuration j (j = i: keeping i) can be reached next. So the subtasks are the transitions
i -> j between non-fall configurations, (2^c - #fall)^2 of them: 16 for the three-contact
compass walker with the hip as the fall contact.

Labels. The thesis writes a configuration as a string, one letter per contact, ``x``
closed and ``o`` open (Fig. 6.14: "xxo" = contacts 1 and 2 closed, 3 open). ``order`` says
which contact each letter stands for (letter k is contact ``order[k]``), so that a system
whose contacts are indexed differently from the thesis's figure reads the thesis's strings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CLOSED, OPEN = "x", "o"


@dataclass(frozen=True)
class ModeSpace:
    """The 2^c configurations of ``n_contacts`` contacts and which of them are falls.

    Args:
      n_contacts: c, in [1, 16].
      fall: indices of the fall contacts (a configuration closing any of them is a fall).
      order: letter k of a label is contact ``order[k]`` (a permutation of 0 .. c-1;
        default the contact indices in order).
      names: optional contact names, for reports.

    Example::

        space = ModeSpace(3, fall=(2,))
        space.non_fall            # (0, 1, 2, 3): bitmasks without bit 2
        space.label(0b011)        # 'xxo'
        len(space.transitions)    # 16
    """

    n_contacts: int
    fall: tuple = ()
    order: tuple | None = None
    names: tuple | None = None

    def __post_init__(self):
        c = self.n_contacts
        if isinstance(c, bool) or not isinstance(c, int | np.integer) or not 1 <= c <= 16:
            raise ValueError(f"n_contacts must be an integer in [1, 16], got {c!r}")
        fall = tuple(int(f) for f in self.fall)
        if any(not 0 <= f < c for f in fall) or len(set(fall)) != len(fall):
            raise ValueError(f"fall must list distinct contact indices in [0, {c - 1}], "
                             f"got {self.fall!r}")
        object.__setattr__(self, "fall", fall)
        order = tuple(range(c)) if self.order is None else tuple(int(k) for k in self.order)
        if sorted(order) != list(range(c)):
            raise ValueError(f"order must be a permutation of 0 .. {c - 1}, got {self.order!r}")
        object.__setattr__(self, "order", order)
        if self.names is not None and len(self.names) != c:
            raise ValueError(f"names must have {c} entries, got {len(self.names)}")

    @property
    def n_configs(self) -> int:
        """2^c."""
        return 1 << self.n_contacts

    @property
    def fall_mask(self) -> int:
        """Bitmask of the fall contacts."""
        return sum(1 << f for f in self.fall)

    def is_fall(self, config: int) -> bool:
        """Whether ``config`` (a bitmask) closes a fall contact."""
        return bool(int(config) & self.fall_mask)

    @property
    def falls(self) -> tuple:
        """The fall configurations (bitmasks), increasing."""
        return tuple(b for b in range(self.n_configs) if self.is_fall(b))

    @property
    def non_fall(self) -> tuple:
        """The non-fall configurations (bitmasks), increasing."""
        return tuple(b for b in range(self.n_configs) if not self.is_fall(b))

    @property
    def transitions(self) -> tuple:
        """The balance subtasks: every ``(i, j)`` of non-fall configurations, keeps
        ``(i, i)`` included, in row-major order of ``non_fall`` (§6.3)."""
        return tuple((i, j) for i in self.non_fall for j in self.non_fall)

    def label(self, config: int) -> str:
        """The thesis's string of a bitmask: letter k is ``x`` if contact ``order[k]`` is
        closed."""
        config = int(config)
        if not 0 <= config < self.n_configs:
            raise ValueError(f"config must be a bitmask in [0, {self.n_configs - 1}], "
                             f"got {config}")
        return "".join(CLOSED if (config >> k) & 1 else OPEN for k in self.order)

    def parse(self, label: str) -> int:
        """The bitmask of a string of ``x`` / ``o`` letters (``label``'s inverse)."""
        s = str(label).strip().lower()
        if len(s) != self.n_contacts or any(ch not in (CLOSED, OPEN) for ch in s):
            raise ValueError(f"a configuration is {self.n_contacts} letters of 'x' (closed) "
                             f"and 'o' (open), got {label!r}")
        return sum(1 << k for ch, k in zip(s, self.order, strict=True) if ch == CLOSED)

    def parse_sequence(self, text) -> tuple:
        """``'xxo,oxo,xxo'`` (or a list of labels / bitmasks) -> tuple of bitmasks; every
        entry must be a non-fall configuration and there must be at least two."""
        items = text.split(",") if isinstance(text, str) else list(text)
        seq = tuple(self.parse(s) if isinstance(s, str) else int(s) for s in items)
        if len(seq) < 2:
            raise ValueError(f"a sequence needs at least two configurations, got {text!r}")
        for b in seq:
            if not 0 <= b < self.n_configs:
                raise ValueError(f"configuration {b} outside [0, {self.n_configs - 1}]")
            if self.is_fall(b):
                raise ValueError(f"configuration {self.label(b)} closes a fall contact; a "
                                 "balanced sequence has none")
        return seq

    def subtask_index(self, i: int, j: int) -> int:
        """Index of the subtask ``i -> j`` in ``transitions``."""
        try:
            return self.transitions.index((int(i), int(j)))
        except ValueError:
            raise ValueError(f"no subtask {i} -> {j}: both must be non-fall configurations "
                             f"{self.non_fall}") from None

    def sequence_subtasks(self, sequence) -> tuple:
        """The subtask indices of a configuration sequence: one per consecutive pair
        (a repeated configuration is its keep subtask)."""
        seq = self.parse_sequence(sequence)
        return tuple(self.subtask_index(a, b) for a, b in zip(seq[:-1], seq[1:], strict=True))

    def transition_label(self, k: int) -> str:
        i, j = self.transitions[k]
        return f"{self.label(i)}->{self.label(j)}"
