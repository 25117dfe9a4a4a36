"""Post-processing of a meshed domain, in ``pipeline``'s order: smoothing with re-meshed patches
around the worst quads (``repatch``), the topological clean-up (``cleanup``), max-min
optimisation. The vertex moves themselves (``quadfront.smoothing``, ``quadfront.optimize``)
sit below, since the engine's closures and the layers use them too."""
