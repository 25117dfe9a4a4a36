"""Policies: a policy proposes each front update; the engine's guard disposes.

``rules`` (policy/rules.py) is the classical advancing-front policy and the
fallback of every learned one.
"""
