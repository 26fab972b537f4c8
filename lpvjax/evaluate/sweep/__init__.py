"""The sweep's grid and how its points run: specifications (TOML) and their grid (:mod:`.spec`), the design
axis (:mod:`.designs`) and its cache (:mod:`.design_cache`), the engines that run points (:mod:`.engines`).

Imports :mod:`lpvjax.evaluate.decisions` and :mod:`lpvjax.evaluate.stats` of the evaluation layer, never
:mod:`lpvjax.evaluate.report` or :mod:`lpvjax.evaluate.run` (the sweep itself, which sits above the report).
"""
