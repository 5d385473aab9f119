"""Contact from the ankle F/T force, debounced (docs/estimation.md, "Contacts"): a foothold
is anchored after ``n_on`` ticks above ``fz_on`` and dropped after ``n_off`` ticks below
``fz_off``; a reading that contradicts the debounced state for fewer ticks (an F/T spike) is
ignored and flagged."""

from __future__ import annotations

from .params import Flag


def debounce(stance, on_count, off_count, contact, ankle_fz, fz_on: float, fz_off: float, n_on: int, n_off: int,
             new_contact: list, usable: list) -> int:
    """One tick of the debounced contact of both soles, in place: ``stance`` (2,) bool,
    ``on_count``/``off_count`` (2,) ints; ``contact`` (2,) the caller's flags (ANDed in),
    ``ankle_fz`` (2,) N. Writes ``new_contact[k]`` (anchor this tick) and ``usable[k]`` (in
    stance, no release pending); returns the flags (``Flag.CONTACT_GLITCH`` or 0)."""
    flags = 0
    for k in range(2):
        fz = float(ankle_fz[k])
        want = bool(contact[k]) and fz > fz_on
        below = (not bool(contact[k])) or fz < fz_off
        new_contact[k] = usable[k] = False
        if stance[k]:
            if below:
                off_count[k] += 1
                if off_count[k] >= n_off:
                    stance[k] = False
                    on_count[k] = 0
                else:
                    flags |= Flag.CONTACT_GLITCH
            else:
                off_count[k] = 0
                usable[k] = True
        elif want:
            on_count[k] += 1
            if on_count[k] >= n_on:
                stance[k] = True
                off_count[k] = 0
                new_contact[k] = True
            else:
                flags |= Flag.CONTACT_GLITCH
        else:
            on_count[k] = 0
    return flags
