"""Test-session set-up: only loopback LLM calls; MuJoCo's OpenGL backend before mujoco loads."""

import os

from prompt2craft.stages.physics.render import configure_gl

# The network guard: a test can reach an LLM only on the loopback server it starts itself.
os.environ.setdefault("PROMPT2CRAFT_FORBID_NETWORK_LLM", "1")

configure_gl()  # MUJOCO_GL is read once, at mujoco's first import
