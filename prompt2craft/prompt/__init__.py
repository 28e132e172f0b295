"""Prompts: the input image and the text sent to the LLM (initial prompt and re-prompts)."""
