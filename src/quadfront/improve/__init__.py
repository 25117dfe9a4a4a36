"""Post-processing of a meshed domain: smoothing, max-min optimisation, re-meshed patches
around the worst quads, the topological clean-up, and ``pipeline`` (their order in ``mesh()``)."""
