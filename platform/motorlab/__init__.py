"""motorlab: the core of the reactive-target experiment platform.

Layers, top to bottom: analysis -> plugins -> core. This package is the core;
it never imports `deathstar`, `sensors` or `motorlab_analysis` directly, only
through the entry-point groups declared in ``motorlab.registry``.
"""

__version__ = "0.1.0"
