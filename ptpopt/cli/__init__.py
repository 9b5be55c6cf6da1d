"""Command-line interface: ``ptpopt optimize|bound|paper|program|identify|info|robots``.

:mod:`.command` builds the parser and dispatches to one module per subcommand
(:mod:`.optimize`, :mod:`.bound`, :mod:`.paper`, :mod:`.program`,
:mod:`.identify`, :mod:`.info`, :mod:`.robots`), each with its
``add_parser(sub)`` and ``run(args)``. They share:

* :mod:`.args`: the flags of several commands and the syntax of their values
  (number lists are strict: ``0.5,1``, no spaces, no empty items, no NaN or
  infinity);
* :mod:`.inputs`: the robot and the move the flags describe;
* :mod:`.outputs`: ``--json``, ``--csv``, ``--html``, ``--plots``,
  ``--ros-yaml``, ``--rosbag``, checked before the work and written all or
  none after it;
* :mod:`.report`: what is printed (errors name the flags the user typed; a
  closed stdout, ``ptpopt paper | head -1``, ends printing quietly).

Start-up is lazy: the heavy packages load inside the subcommands' functions.
:func:`main` is the entry point of the ``ptpopt`` console script and of
``python -m ptpopt``.
"""

from .command import build_parser, main

__all__ = ["build_parser", "main"]
