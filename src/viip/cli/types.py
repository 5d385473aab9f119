"""The argparse value types of the options, and the parser whose errors are one line.

argparse prefixes a type's message with "argument --NAME: ".
"""

from __future__ import annotations

import argparse
import math
import re

from .exits import EXIT_BAD_INPUT, one_line


#: a number as the options take it: ASCII digits, an optional sign, point and exponent
#: (float() also takes "٣", "１", "1_0" and surrounding blanks, which are refused), or the
#: words inf / nan, which the types then refuse with their range
NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|[+-]?(inf|infinity|nan)", re.ASCII | re.IGNORECASE)
INTEGER = re.compile(r"[+-]?\d+", re.ASCII)


class Parser(argparse.ArgumentParser):
    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        # "--push -1e-3", "--height -inf" are values, not options: the value is then
        # refused by its type with a message naming it (argparse only knows -1 and -.5)
        self._negative_number_matcher = re.compile(
            r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?(,[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)?$|^-(inf|infinity|nan)$",
            re.IGNORECASE)

    def error(self, message):  # one line, exit 2 (argparse prints usage + error otherwise)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: {one_line(message)} (see '{self.prog} --help')\n")


def finite(unit, lo=None, lo_open=False, hi=None):
    """argparse type: a finite float with optional bounds."""
    u = f" {unit}" if unit else ""

    def allowed():
        parts = []
        if lo is not None:
            parts.append(f"{'>' if lo_open else '>='} {lo:g}{u}")
        if hi is not None:
            parts.append(f"<= {hi:g}{u}")
        return "a finite number" + (" " + " and ".join(parts) if parts else "")

    def parse(text):
        if not NUMBER.fullmatch(text):
            raise argparse.ArgumentTypeError(f"got {text!r}; must be {allowed()}, written in ASCII digits")
        x = float(text)
        if (not math.isfinite(x) or (lo is not None and (x <= lo if lo_open else x < lo))
                or (hi is not None and x > hi)):
            raise argparse.ArgumentTypeError(f"got {text}; must be {allowed()}")
        return x
    parse.__name__ = "number"
    return parse


def nonneg_int(text):
    if not INTEGER.fullmatch(text) or len(text) > 20:
        raise argparse.ArgumentTypeError(f"got {text!r}; must be an integer >= 0, written in ASCII digits")
    x = int(text)
    if x < 0:
        raise argparse.ArgumentTypeError(f"got {text}; must be an integer >= 0")
    return x


def frame_pair(text):
    """argparse type: 'LEFT,RIGHT' -> {'left': LEFT, 'right': RIGHT}."""
    parts = [s.strip() for s in text.split(",")]
    if len(parts) != 2 or not all(parts):
        raise argparse.ArgumentTypeError(f"got {text!r}; must be two frame names LEFT,RIGHT separated by a comma")
    return {"left": parts[0], "right": parts[1]}



def size_pair(text):
    """argparse type: 'LENGTH,WIDTH' -> (length, width), two finite numbers > 0 (m)."""
    parts = [t.strip() for t in text.split(",")]
    try:
        vals = tuple(float(t) for t in parts)
    except ValueError:
        vals = ()
    if len(vals) != 2 or not all(math.isfinite(v) and v > 0 for v in vals):
        raise argparse.ArgumentTypeError(f"got {text!r}; must be two numbers > 0, LENGTH,WIDTH in m")
    return vals


#: the named push directions (world frame) and what an angle means
PUSH_AXES = ("+x", "-x", "+y", "-y")


def push_direction(text):
    """argparse type: "+x", "-x", "+y", "-y", or an angle in degrees (world frame,
    counter-clockwise from +x: 90 is +y, the robot's left), returned as given (text)."""
    if text in PUSH_AXES:
        return text
    if NUMBER.fullmatch(text) and math.isfinite(float(text)):
        return text
    raise argparse.ArgumentTypeError(f"got {text!r}; must be one of {', '.join(PUSH_AXES)} or an angle in degrees "
                                     "(counter-clockwise from +x, 90 = +y), a finite number")
