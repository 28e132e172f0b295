"""The data model: the plan format, scenes, categories, posed assemblies, reports and verdicts."""
