"""Errors raised while declaring or composing a graph-based model."""


class ModelDeclarationError(ValueError):
    """A component, connection or design declaration is malformed.

    The message always names the offending component, edge, vertex or connection.
    """
