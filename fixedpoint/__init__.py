"""gfonet's fixed-point side: the C core (firmware_c/) made usable from Python.

- ``qformat``: the Q(31-F).F number format, round half up, saturation, format suggestions;
- ``scaling``: magnitude scaling of a physical problem into the number range, and its steps;
- ``constants``: the raw constants handed to the core (``FixedPointProblem``, ``prepare``);
- ``model``: the bit-true numpy model of the core, batched over problems;
- ``binding``: the compiled core (``CCore``, raw integers, errors as ``CoreError``);
- ``core``: ``FixedPointSolver``, the core on a physical problem (set_wrench / run / solve).
"""
