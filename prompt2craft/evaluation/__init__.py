"""Evaluation: shape similarity against reference meshes, datasets, sweeps, run logs, reports and
the mesh-fitting baseline. Import each from its module (``prompt2craft.evaluation.sweep``,
``.report``, ``.metrics``, ``.dataset``, ``.baseline``, …); the package exports nothing, so no
name here hides a module of the same name."""
