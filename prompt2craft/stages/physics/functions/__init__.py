"""Function tests: the paper's ``hit``, ``support``, ``rolling`` (v1) and the stricter v2."""
