"""The methods of another shape than the preference methods, one plugin module each (gail, airl, ssrr, me_irl,
giril, simple): each defines ``METHOD`` (or ``METHODS``) with the stages it brings, as declarations whose code
is named, ``"module:function"``, not imported (``adversarial_stages`` for gail, airl and me_irl, ``ssrr_stages``,
``giril_stages``): the plugins import no torch or Stable-Baselines3, so the registry is read without them, and a
stage's code is imported when the stage is built.

The :class:`Method` type, the registry (:func:`methods`, :func:`get_method`) and :data:`PREFERENCE_STAGES`
are :mod:`lerp.pipeline.method`'s, beside the Stage type, and importable from here too.
"""

from lerp.pipeline.method import PREFERENCE_STAGES, Method, get_method, methods

__all__ = ["PREFERENCE_STAGES", "Method", "get_method", "methods"]
