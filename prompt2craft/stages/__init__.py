"""The three checks of an answer (format, position, physics) and ``judge``, which chains them."""
