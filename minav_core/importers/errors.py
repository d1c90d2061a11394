"""Errors of the real-data importers: each one line, naming the file, topic or key."""

from __future__ import annotations


class IngestError(ValueError):
    """A recorded log that cannot become a trajectory shard."""


class MissingTopicError(IngestError):
    """The bag has no topic of the configured name (or of the wrong message type)."""


class EmptySourceError(IngestError):
    """The bag or folder holds no messages, frames or commands."""


class NoOverlapError(IngestError):
    """The frame and command streams do not share enough time to fill one episode."""


class UnreadableImageError(IngestError):
    """A frame that cannot be decoded (corrupt bytes, unknown encoding, bad size)."""


class BadCommandsError(IngestError):
    """A commands (or odometry) CSV with missing columns or non-numeric values."""
