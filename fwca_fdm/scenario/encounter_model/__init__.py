"""MIT Lincoln Laboratory Bayesian-network encounter models: reader and track sampler.

``reader`` parses and validates a model file (SI bin edges), ``tables`` turns counts
into conditional probabilities, ``sampler`` draws tracks (the campaign layer's entry
is :func:`sample_intruder_tracks`), ``reference`` is the one-track slow truth of the
sampler, ``validation`` compares sampled marginals with the counts, ``pairing``
places a track against an ownship at CPA, ``tracks_csv`` writes tracks. See ``docs/encounter_models.md``.
"""
