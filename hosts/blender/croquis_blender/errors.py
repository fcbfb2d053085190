"""The add-on's own error: what cannot be mapped or read, said to the
user as an error report (every module raises it; nothing below it)."""


class MappingError(Exception):
    """The armature, action, stroke or camera cannot be used (the message
    says why)."""
