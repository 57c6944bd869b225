"""Sub-commands of the ``didymosnet`` CLI, one module each.

Each module defines ``NAME`` (the sub-command), ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``. ``didymosnet.cli`` finds
them by listing this package, so adding a command is adding one file. Keep
imports of heavy libraries (torch, cv2) inside ``run`` so ``--help`` is fast.
"""
