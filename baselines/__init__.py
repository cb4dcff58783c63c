"""Reference agents of the eX² paper's Table I: ``baselines.random``, ``baselines.curiosity``
(without the repeated-action penalty; RGB, depth or RGB + depth) and ``baselines.ex2`` (the
full agent). ``baselines.train`` (``ex2-train``) trains them; shipped checkpoints live in
``baselines/checkpoints/`` with the commands that produced them."""
