# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
What every console script shares: one-line usage errors with exit status 2, and comma-separated choices.

A user's typo gets one line naming the argument, the value and what is allowed, and exit status 2, never a
traceback (argparse's own ``error`` prints the whole usage first). ROS-free.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, NoReturn

if TYPE_CHECKING:
    from collections.abc import Callable

__all__ = ['ArgumentParser', 'comma_list']


class ArgumentParser(argparse.ArgumentParser):
    """argparse with a one-line ``error``: ``prog: error: ...`` on stderr, exit status 2."""

    def error(self, message: str) -> NoReturn:
        """Print one line and exit with status 2."""
        print(f'{self.prog}: error: {message} (--help for usage)', file=sys.stderr)
        raise SystemExit(2)


def comma_list(allowed: tuple[str, ...]) -> Callable[[str], list[str]]:
    """An argparse ``type`` for a comma-separated list whose every item is one of allowed."""

    def parse(text: str) -> list[str]:
        items = [t.strip() for t in text.split(',') if t.strip()]
        bad = [t for t in items if t not in allowed]
        if bad or not items:
            msg = f'{",".join(bad) or repr(text)} is not one of {", ".join(allowed)}'
            raise argparse.ArgumentTypeError(msg)
        return items

    return parse
