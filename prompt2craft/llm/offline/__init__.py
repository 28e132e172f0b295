"""Offline backends, not LLMs: the template planner, replayed answers, a scripted backend."""
