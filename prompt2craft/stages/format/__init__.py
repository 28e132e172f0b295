"""The format stage: an LLM's raw answer -> a validated ``CraftPlan`` or classified failures."""
