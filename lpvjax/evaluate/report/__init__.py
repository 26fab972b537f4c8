"""What a sweep or a paper run writes: the sweep outputs and report.md (:mod:`.outputs`), its text and
sections (:mod:`.text`, :mod:`.studies`, :mod:`.variants`, :mod:`.baselines`, :mod:`.designs`, shared pieces
in :mod:`.common`), the figures (:mod:`.plots`), the paper's figures (:mod:`.paper`) and the paired comparison
of two runs (:mod:`.compare`).

Imports :mod:`lpvjax.evaluate.sweep`, :mod:`lpvjax.evaluate.decisions` and :mod:`lpvjax.evaluate.stats`,
never :mod:`lpvjax.evaluate.run` (which calls the report writer).
"""
