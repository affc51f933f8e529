"""Reviews of recorded runs beyond :mod:`rotor_bag.review` (``bag_review``, :mod:`.cli`):
a plant model's prediction of the bag, and the papers' figures (``paper``,
``make paper``).
"""
