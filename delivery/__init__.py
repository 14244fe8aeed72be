"""Delivery: finished frames into movies, image sequences and checked deliverables (issue 15).

Library first, no dask and no journal here: the farm's encode/deliver tasks call these.
``DELIVERABLES`` maps a ``deliver:`` item's kind (``movie``, ``sequence``) to its spec dataclass;
the names below are imported on first use (``farm validate`` loads neither PyAV nor OpenImageIO).

Example
-------
>>> DELIVERABLES.names()
('movie', 'sequence')
"""
from __future__ import annotations

from projections.registry import Registry, lazy_exports

#: A ``deliver:`` item's kind → its spec dataclass.
DELIVERABLES = Registry("deliverable kind", {
    "movie": "delivery.spec:MovieDeliverable",
    "sequence": "delivery.spec:SequenceDeliverable",
})

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "spec": ("MovieDeliverable", "SequenceDeliverable", "Chunk", "parse_rate"),
    "codecs": ("CODECS", "Codec", "available", "codec_problems"),
    "colour": ("to_display", "picture"),
    "movie": ("plan_chunks", "encode_chunk", "join_chunks", "encode_movie", "ChunkResult", "MovieResult"),
    "sequence": ("write_sequence", "verify_sequence", "SequenceResult"),
    "verify": ("verify_movie", "VerifyReport", "psnr"),
    "errors": ("DeliveryError", "DeliveryInputError", "DeliverySpecError", "EncodeError", "VerificationError",
               "DeliveryWarning"),
    "qc": ("QcSettings", "QcReport", "frame_stats", "frame_problems", "sequence_checks"),  # H5's module
}, globals())
__all__ = ["DELIVERABLES", *__all__]
