"""Scorers: pure functions over episode records (nothing here knows about agents).

- ``ex2_gym.metrics.captions``: coverage, diversity, loquacity (paper Section IV-B);
- ``ex2_gym.metrics.language``: spaCy nouns and GloVe similarity;
- ``ex2_gym.metrics.speech_records``: the speech-record and caption-score file formats;
- ``ex2-score-captions`` (``ex2_gym.metrics.cli``): score a records file, print Table II's row.
"""
