# Copyright 2026 The tmrp_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""
What the node executables share: --help from the parameter schema, and spinning a node with one-line start-up errors.

Used by tmrp_register_node and tmrp_synthetic_publisher (rclpy).
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import tempfile
from typing import TYPE_CHECKING, Any

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from tmrp_ros.core import TmrpError

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator

    from rclpy.node import Node

__all__ = ['spin_node', 'usage', 'wants_help']


def usage(executable: str, summary: str, parameters: tuple[Any, ...]) -> str:
    """--help text of a node executable: what it does, how to pass parameters, each parameter with its default."""
    lines = [
        f'usage: {executable} [--help] [--ros-args -p NAME:=VALUE ... --params-file FILE -r FROM:=TO ...]',
        '',
        summary,
        '',
        'parameters (default; -p name:=value or --params-file):',
    ]
    for p in parameters:
        choices = f' [{" | ".join(p.choices)}]' if p.choices else ''
        lines.append(f'  {p.name} (default {p.default!r}){choices}')
        lines.append(f'      {p.description}')
    return '\n'.join(lines)


def wants_help(args: list[str] | None) -> bool:
    """True when -h or --help comes before any --ros-args (the arguments that are the program's own)."""
    argv = list(sys.argv[1:] if args is None else args)
    own = argv[: argv.index('--ros-args')] if '--ros-args' in argv else argv
    return any(a in ('-h', '--help') for a in own)


def spin_node(factory: Callable[[], Node], name: str, args: list[str] | None = None) -> None:
    """
    Init rclpy, build the node, spin it until Ctrl-C or the context ends, then clean up (Humble-portable form).

    Anything that goes wrong at start-up (bad parameters or ROS arguments, a wrong type) prints one line naming it
    and exits with status 2, without a traceback.
    """
    try:
        with _stderr_held() as held:
            rclpy.init(args=args)
    except Exception as err:  # rcl's own log line about the arguments is dropped: ours says it in one line
        print(f'{name}: cannot start: {_one_line(err).split(". Error:")[0]}', file=sys.stderr)
        raise SystemExit(2) from None
    sys.stderr.write(held.getvalue())
    node: Node | None = None
    try:
        try:
            node = factory()
        except (TmrpError, *_rclpy_parameter_errors()) as err:  # type: ignore[misc]
            print(f'{name}: {_one_line(err)}', file=sys.stderr)
            raise SystemExit(2) from None
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


@contextlib.contextmanager
def _stderr_held() -> Iterator[io.StringIO]:
    """Collect what C code writes to file descriptor 2 while the block runs (the caller decides whether to show it)."""
    held = io.StringIO()
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield held
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            held.write(tmp.read().decode('utf-8', 'replace'))


def _rclpy_parameter_errors() -> tuple[type[Exception], ...]:
    """The parameter exceptions of rclpy (a parameter type it refuses before we see the value)."""
    from rclpy import exceptions

    names = ('ParameterException', 'InvalidParameterTypeException', 'InvalidParameterValueException')
    return tuple(getattr(exceptions, n) for n in names if hasattr(exceptions, n))


def _one_line(err: BaseException) -> str:
    text = ' '.join(str(err).split())
    return text or type(err).__name__
