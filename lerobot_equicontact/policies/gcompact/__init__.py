"""G-CompACT: ACT on left-invariant inputs (GCEV, wrench, wrist images) with a FiLM-conditioned backbone.

Files follow LeRobot's layout: ``configuration_gcompact`` (``GCompactConfig``, registered as
``gcompact``), ``modeling_gcompact`` (``GCompactPolicy``), ``processor_gcompact``
(``make_gcompact_pre_post_processors``), plus ``vision`` (backbones, FiLM) and ``text`` (the frozen
text encoder and its embedding cache). Only the configuration is imported here, so that importing
the plugin stays light.
"""

from .configuration_gcompact import GCompactConfig

__all__ = ["GCompactConfig"]
