"""Infrastructure shared by every design capability and by ``fmus`` and ``harness``:
command-line argument types and the one-line-error parser (:mod:`.cli_types`),
the project's JSON file reader (:mod:`.json_files`), the progress bar
(:mod:`.progress`).

May import: the standard library and numpy only (no other project package).
"""
