"""The advancing-front engine: the advancing loop (``advance``), the closures of the loops it
leaves (``closure``) and the region-wide splits (``splits``)."""
from .advance import EngineResult, advance

__all__ = ["EngineResult", "advance"]
