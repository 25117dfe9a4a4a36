"""The advancing-front engine: the front, the guard, the front updates and the loop.

``protocol`` is what a policy and the engine agree on (the named ``Front``, update types,
proposal rows, counters); ``front`` the front's arrays (loops, candidate heap, spatial grid);
``guard`` the validity checks of a proposed quad; ``update`` the front updates;
``advance`` the loop and ``advance.advance()``, which meshes one region with a bound policy.
"""
