"""Retrain the frozen reference surprisal model (``ex2_gym/metrics/reference/``) from the
checkout, with the recipe :data:`ex2_gym.metrics.surprisal.REFERENCE_RECIPE` (run by
:func:`~ex2_gym.metrics.surprisal.train_reference`): a tool of the repository, which writes
into the checkout's package folder (the installed library never does). A new model is a new
reference version: every published result names the one it was scored by.

    python benchmark/reference_surprisal.py
"""

from ex2_gym.metrics.surprisal import REFERENCE_PATH, REFERENCE_RECIPE, train_reference

if __name__ == "__main__":
    print(train_reference(REFERENCE_PATH, **REFERENCE_RECIPE))
