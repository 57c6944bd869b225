"""User-facing pipeline steps behind the CLI: extract → match → verify → track / COLMAP export.

Each step is a library call (``extract_features``, ``match_features``, ``track_sequence``,
``export_colmap``, ``match_image_pair``) that the thin commands in :mod:`didymosnet.commands`
parse arguments for. File layouts are documented in ``docs/cli.md`` and in :mod:`didymosnet.features.h5files`.
"""
