"""Developer tools behind ``lpvjax bench``: the JAX batch against a vectorized NumPy loop (:mod:`.batch`), the
bare plant-plus-products floor the step is reported beside (:mod:`.floor`), and the ablation of the step's
components (:mod:`.profile`).  They time the simulator; nothing of the simulator or the evaluation imports them.
"""
