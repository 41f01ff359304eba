"""The methods of another shape than the preference methods, one plugin module each (gail, airl, ssrr, me_irl,
giril, simple): each defines ``METHOD`` (or ``METHODS``) with the stages it brings.

The :class:`Method` type, the registry (:func:`methods`, :func:`get_method`) and :data:`PREFERENCE_STAGES`
are :mod:`lerp.pipeline.method`'s, beside the Stage type, and importable from here too.
"""

from lerp.pipeline.method import PREFERENCE_STAGES, Method, get_method, methods

__all__ = ["PREFERENCE_STAGES", "Method", "get_method", "methods"]
