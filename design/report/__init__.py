"""The reproduction report: every checkable claim of the three papers beside the project's computed result.

``python -m design report -o build/report`` writes a static HTML report (an
index and one page per paper). Each claim of the registry
(:mod:`design.report.registry`) names where the paper makes it, what the
paper prints (typed in, as the paper's value) and a check that computes the
project's value and the status (reproduced, refuted, different setup, not
attempted) when the report is made, from the design artifacts
(:mod:`design.report.workspace` reuses the up-to-date ones and runs the
commands for the missing ones).

=======================  ======================================================
``registry.py``          Claim, Outcome, the statuses, the comparison rules
``workspace.py``         artifacts: freshness, running the design commands,
                         figures copied beside the report
``shin.py``              claims of Shin (NASA/CR-2007-213926)
``fujimori.py``          claims of Fujimori (descriptor polytopic model)
``szaszi.py``            claims of Szaszi, Marcos, Balas and Bokor (LPV FDI)
``errata.py``            the errata shown by named tests of the suite; the
                         README errata section generated from the registry
``html.py``              the static pages
``cli.py``               the ``report`` command
=======================  ======================================================

The top layer of ``design``: it may import every capability (``flight``,
``qlpv``, ``polytopic``, ``fdi``, ``control``, ``closed_loop``) and the
lower layers, never ``design.__main__``; nothing in ``design`` imports it
except ``design.__main__``.
"""
